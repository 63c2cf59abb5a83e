# EPoG with the uninformed belief: nearest unexplored room, then nearest receptacle (the lower
# bound for any prior), repairs as llm=offline. A bound row beside an LLM's EPoG.
name: epog_uninformed
predictor: uninformed
