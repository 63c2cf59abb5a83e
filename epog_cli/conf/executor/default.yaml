# The PyBullet world (DIRECT mode): every setting keeps the schema's default
# (epog_cli/executor/config.py: ExecutorConfig); override any field, e.g. executor.lift_steps=30.
# Two exceptions per episode are injected from the seed (executor.inject_exceptions=false: none).
