# LLM planner: the LLM alone plans the next actions from the scene text and feedback.
name: llm
max_failed_attempts: 20
max_steps: 200
