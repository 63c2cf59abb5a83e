# EPoG (paper Algorithms 1 and 2): belief estimation, edit operations, ordering search, local planner.
name: epog
search: exact
max_expansions: null
close_after: false
repair_depth: 3
max_steps: 300
max_repairs: 20
max_replans: 60
