# No generative model and no prior: the nearest unexplored room, then the nearest receptacle in it
# (the lower bound for any belief estimate); repairs as llm=offline.
backend: uninformed
model: null
