# EPoG with ProcTHOR's own placement statistics as the belief (the upper bound for a commonsense
# prior: the houses are drawn from it), repairs as llm=offline. A bound row beside an LLM's EPoG.
name: epog_prior
search: exact
max_expansions: null
close_after: false
repair_depth: 3
max_steps: 300
max_repairs: 20
max_replans: 60
predictor: offline
