# The default scene: the first breakfast scene of the shipped paper set.
id: paper/breakfast_00
