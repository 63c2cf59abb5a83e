# How hard the exceptions are (DESIGN.md §7): 0-4 exceptions per episode, single or compound (two on one
# action), for EPoG with its three offline local planners' settings beside Exp. + PoG, on the 46 paper
# scenes x 3 seeds. With llm=offline: EPoG's repairs by the model-world search (epog), by the rule set
# (epog_rules), EPoG with the uninformed belief (epog_uninformed), and Exp. + PoG (rules).
# `epog report DIR` prints SR, EN and TD per variant; `--figures DIR` draws SR and TD against K.
name: stress
methods: [epog, epog_rules, epog_uninformed, explore_pog]
scene_set: paper
tasks: null
scenes: null
seeds: [0, 1, 2]
variants:
  - {exceptions_per_episode: 0}
  - {exceptions_per_episode: 1}
  - {exceptions_per_episode: 2}
  - {exceptions_per_episode: 2, compound: true}
  - {exceptions_per_episode: 3}
  - {exceptions_per_episode: 3, compound: true}
  - {exceptions_per_episode: 4}
  - {exceptions_per_episode: 4, compound: true}
