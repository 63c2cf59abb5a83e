"""Planning (paper §IV, DESIGN.md §6): pure logic over frozen values, no I/O.

* ``primitives`` / ``interfaces`` — the shared vocabulary and the seams (predictor, repairer, env);
* ``belief`` — knowledge, belief graph with placeholders, EstimateBeliefGraph, UpdateGraph;
* ``edits`` — goal binding, graph edit operations and their static constraints;
* ``search`` — the ordering problem and the searches ``exact`` (A*), ``dfs`` (Alg. 2), ``brute``;
* ``simulate`` — a symbolic simulator that replays plans on a belief, checking preconditions;
* ``loop`` — the global loop (Alg. 1) ``run_epog``; ``local`` — the local planner;
* ``rules`` — rule-based exception handling (explore_pog, oracle, offline repairs).
"""
