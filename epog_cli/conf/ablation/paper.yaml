# The paper's ablation (Table II): four methods + the two bound rows of EPoG (ProcTHOR prior, uninformed)
# + oracle x the 46 paper scenes x 3 seeds (obstacles and ties differ per seed).
name: paper
methods: [llm, explore_llm, explore_pog, epog, epog_prior, epog_uninformed, oracle]
scene_set: paper
tasks: null
scenes: null
seeds: [0, 1, 2]
