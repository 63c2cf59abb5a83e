# Oracle: the true scene known, optimal order, rule-based handling; the lower bound on TD.
name: oracle
search: exact
close_after: false
max_steps: 300
max_repairs: 20
