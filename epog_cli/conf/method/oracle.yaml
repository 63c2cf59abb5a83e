# Oracle: the true scene known, optimal order, rule-based (reactive) repairs: a full-knowledge
# reference for TD, not a strict lower bound (its repairs' walks are not foreseen).
# Every knob keeps the schema's default (epog_cli/config.py: MethodConf).
name: oracle
