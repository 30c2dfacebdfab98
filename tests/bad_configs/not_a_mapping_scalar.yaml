# expect: top level
just some text
