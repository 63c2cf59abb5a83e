# LLM planner: the LLM alone plans the next actions from the scene text and feedback.
name: llm
max_steps: 200
