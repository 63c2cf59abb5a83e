# Oracle: the true scene known, optimal order, rule-based handling; the lower bound on TD.
# Every knob keeps the schema's default (epog_cli/config.py: MethodConf).
name: oracle
