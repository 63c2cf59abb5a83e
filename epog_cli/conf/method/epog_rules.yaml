# EPoG with the Exp.+PoG rule set as its local planner (jiao2022) instead of the model-world search:
# the stress ablation's contrast between repair planners.
name: epog_rules
repair: rules
