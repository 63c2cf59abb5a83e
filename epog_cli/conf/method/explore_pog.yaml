# Exploration + PoG: explore the whole house first, then edit operations + ordering search,
# rule-based exception handling. The exploration tour takes steps, hence the larger step budget.
name: explore_pog
max_steps: 400
