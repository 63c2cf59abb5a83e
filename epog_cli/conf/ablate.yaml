# A sweep: `epog ablate [OVERRIDES...]`; cells = methods x scenes (x seeds), resumable.
defaults:
  - ablate_schema
  - scene: default
  - task: breakfast
  - method: epog
  - llm: offline
  - executor: default
  - metrics: default
  - ablation: paper
  - _self_

seed: 0
launcher: local
workers: 1
dask_address: null
out: results/ablate/${ablation.name}-${llm.backend}
