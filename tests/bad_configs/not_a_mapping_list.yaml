# expect: top level
- followers
- edges
