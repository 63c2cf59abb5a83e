# The paper's ablation (Table II): four methods + oracle x the 46 paper scenes x 3 seeds (obstacles and ties differ per seed).
name: paper
methods: [llm, explore_llm, explore_pog, epog, oracle]
scene_set: paper
tasks: null
scenes: null
seeds: [0, 1, 2]
