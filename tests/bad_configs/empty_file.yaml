# expect: top level
