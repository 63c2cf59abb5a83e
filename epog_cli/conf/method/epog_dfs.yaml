# EPoG with the paper's depth-first branch-and-bound ordering search (Algorithm 2).
name: epog_dfs
search: dfs
max_expansions: 200000
close_after: false
repair_depth: 3
max_steps: 300
max_repairs: 20
max_replans: 60
