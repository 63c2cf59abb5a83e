# A quick cut of the paper ablation: the first scene of each task, all five methods, one seed.
# Meant for slow models (llm=local runs SmolLM2 on the CPU): `epog ablate ablation=paper_small llm=local`.
name: paper_small
methods: [llm, explore_llm, explore_pog, epog, oracle]
scene_set: paper
tasks: null
scenes: [paper/bath_00, paper/bedroom_work_00, paper/breakfast_00, paper/movie_snack_00, paper/tea_relax_00]
seeds: [0]
