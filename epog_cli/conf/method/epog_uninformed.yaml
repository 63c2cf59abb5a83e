# EPoG with the uninformed belief: nearest unexplored room, then nearest receptacle (the lower
# bound for any prior), repairs as llm=offline. A bound row beside an LLM's EPoG.
name: epog_uninformed
search: exact
max_expansions: null
close_after: false
repair_depth: 3
max_steps: 300
max_repairs: 20
max_replans: 60
predictor: uninformed
