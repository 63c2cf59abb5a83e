"""Least-cost assignment for the exact search's lead-in bound (pure Python: the matrices have one
row per object still to move, at most a few dozen, where a compiled solver's call overhead and
its import would cost more than the work).

``cost[r][c]`` is the cost of giving row ``r`` column ``c``; every row gets a distinct column,
there are at least as many columns as rows. A forbidden pair gets a large finite cost (see
:func:`forbidden_cost`), so every matrix has an assignment.
"""

from __future__ import annotations

Matrix = list[list[float]]


def forbidden_cost(cost: Matrix) -> float:
    """Return a cost larger than any assignment of finite entries of ``cost`` can sum to: a pair
    given it is used only when no assignment avoids such pairs."""
    top = 0.0
    for row in cost:
        for x in row:
            if x < float("inf") and x > top:
                top = x
    return 1.0 + (len(cost) + 1) * top


def solve(cost: Matrix) -> tuple[float, list[int], list[float], list[float]]:
    """Return (least total, the column of each row, row potentials u, column potentials v) of the
    assignment of every row to a distinct column. The potentials are a dual solution:
    ``u[r] + v[c] <= cost[r][c]`` for every pair, with equality on the assigned ones, and
    ``v[c] <= 0``. (Shortest augmenting paths, one row at a time, O(rows² · columns).)"""
    n = len(cost)
    m = len(cost[0]) if n else 0
    if n == 1:  # one row: its cheapest column (u = that cost, v = 0 is a dual solution)
        best = min(range(m), key=cost[0].__getitem__)
        return cost[0][best], [best], [cost[0][best]], [0.0] * m
    inf = float("inf")
    u = [0.0] * (n + 1)
    v = [0.0] * (m + 1)
    owner = [0] * (m + 1)  # owner[c]: 1-based row holding column c (0: none); column 0 is the root
    way = [0] * (m + 1)
    for i in range(1, n + 1):
        owner[0], j0 = i, 0
        minv = [inf] * (m + 1)
        used = [False] * (m + 1)
        while True:
            used[j0] = True
            i0 = owner[j0]
            row, ui, delta, j1 = cost[i0 - 1], u[i0], inf, 0
            for j in range(1, m + 1):
                if not used[j]:
                    cur = row[j - 1] - ui - v[j]
                    if cur < minv[j]:
                        minv[j], way[j] = cur, j0
                    if minv[j] < delta:
                        delta, j1 = minv[j], j
            for j in range(m + 1):
                if used[j]:
                    u[owner[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if owner[j0] == 0:
                break
        while j0:
            j1 = way[j0]
            owner[j0] = owner[j1]
            j0 = j1
    col = [0] * n
    for j in range(1, m + 1):
        if owner[j]:
            col[owner[j] - 1] = j - 1
    total = 0.0
    for r in range(n):
        total += cost[r][col[r]]
    return total, col, u[1:], v[1:]


def with_each_column_free(cost: Matrix) -> list[float]:
    """Return, for each column ``c`` of an ``n × (n + 1)`` matrix, the least cost of assigning
    every row to a distinct column other than ``c``.

    One assignment leaves some column ``c*`` free; freeing ``c`` instead moves rows along an
    alternating path (row r leaves its column for another), whose cost is the path's length in
    the graph of columns with an arc ``x → col[r]`` of length ``cost[r][x] - cost[r][col[r]]``.
    With the potentials those lengths become ``cost[r][x] - u[r] - v[x] >= 0``, so one Dijkstra
    from ``c*`` gives every column's value."""
    n = len(cost)
    if n == 0:
        return [0.0]
    if n == 1:
        return [cost[0][1], cost[0][0]]
    total, col, u, v = solve(cost)
    m = n + 1
    taken = set(col)
    free = next(c for c in range(m) if c not in taken)
    inf = float("inf")
    dist = [inf] * m
    dist[free] = 0.0
    done = [False] * m
    for _ in range(m):
        x, best = -1, inf
        for c in range(m):
            if not done[c] and dist[c] < best:
                x, best = c, dist[c]
        if x < 0:
            break
        done[x] = True
        vx = v[x]
        for r in range(n):
            y = col[r]
            if not done[y]:
                w = best + cost[r][x] - u[r] - vx
                if w < dist[y]:
                    dist[y] = w
    vf = v[free]
    return [total + dist[c] + vf - v[c] if dist[c] < inf else inf for c in range(m)]
