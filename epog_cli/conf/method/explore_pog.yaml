# Exploration + PoG: explore the whole house first, then edit operations + ordering search,
# rule-based exception handling.
name: explore_pog
search: exact
close_after: false
max_steps: 400
max_repairs: 20
