# EPoG with ProcTHOR's own placement statistics as the belief (the upper bound for a commonsense
# prior: the houses are drawn from it), repairs as llm=offline. A bound row beside an LLM's EPoG.
name: epog_prior
predictor: offline
