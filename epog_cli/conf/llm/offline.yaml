# No generative model: locations from ProcTHOR's placement statistics, repairs from the rule set.
backend: offline
model: null
