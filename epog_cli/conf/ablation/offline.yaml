# The methods that run without a generative model, on the 46 paper scenes.
name: offline
methods: [explore_pog, epog, oracle]
scene_set: paper
tasks: null
scenes: null
seeds: [0]
