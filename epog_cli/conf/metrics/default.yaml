# How a record measures an episode: every setting keeps the schema's default
# (epog_cli/config.py: MetricsConf); metrics.explored=room counts EN as the authors' release does
# (docs/protocol-variants.md).
