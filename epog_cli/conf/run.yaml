# One episode: `epog run [OVERRIDES...]`, e.g. `epog run scene.id=paper/bath_00 task=bath method=oracle`.
defaults:
  - run_schema
  - scene: default
  - task: breakfast
  - method: epog
  - llm: offline
  - executor: default
  - metrics: default
  - _self_

seed: 0
out: results/runs
