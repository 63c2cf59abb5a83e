# EPoG (paper Algorithms 1 and 2): belief estimation, edit operations, ordering search, local planner.
# Every knob keeps the schema's default (epog_cli/config.py: MethodConf).
name: epog
