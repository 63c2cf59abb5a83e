# Answers only from the response cache; a miss is an error. Set llm.model to the recorded model.
backend: replay
model: null
