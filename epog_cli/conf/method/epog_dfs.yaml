# EPoG with the paper's depth-first branch-and-bound ordering search (Algorithm 2).
# The other knobs keep the schema's default (epog_cli/config.py: MethodConf).
name: epog_dfs
search: dfs
max_expansions: 200000
