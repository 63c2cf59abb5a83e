"""The obstacle search's vectorised screens (executor/inject_screen.py, the numpy parts of
inject.py, inject_access.py and inject_block.py) against plain per-box loops that share none of
their code: the same candidates, in the same order, the same floats; and the instability bridges
(inject_unstable.py) against their geometric contract, from their boxes alone."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest


from epog_cli.executor.config import ExecutorConfig  # noqa: E402
from epog_cli.executor.inject import _targets, obstacle_assets  # noqa: E402
from epog_cli.executor.inject_access import BOX_TYPE, access_candidates, box_assets, inner_floor  # noqa: E402
from epog_cli.executor.inject_block import Sight, reach_poses  # noqa: E402
from epog_cli.executor.inject_screen import TOL, Occupied  # noqa: E402
from epog_cli.scene.catalog import load_task  # noqa: E402
from epog_cli.scene.io import load_scene  # noqa: E402
from epog_cli.scene.model import Box  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENES = [("bath_05", "bath"), ("bedroom_work_01", "bedroom_work"), ("breakfast_01", "breakfast"),
          ("tea_relax_00", "tea_relax"), ("movie_snack_02", "movie_snack")]


def _load(name: str, task: str):
    return load_scene(ROOT / "epog_cli" / "scenes" / "paper" / f"{name}.json"), load_task(task)


def _overlaps(a: Box, b: Box, tol: float) -> bool:
    """Brute force: interpenetration by more than ``tol`` on each axis, one axis at a time."""
    for i in range(3):
        lo = max(a.center[i] - a.size[i] / 2, b.center[i] - b.size[i] / 2)
        hi = min(a.center[i] + a.size[i] / 2, b.center[i] + b.size[i] / 2)
        if not hi - lo > tol:
            return False
    return True


def _free(scene, box: Box, allowed) -> bool:
    return not any(_overlaps(box, n.box, TOL) for n in scene.nodes()
                   if n.box is not None and n.kind in ("receptacle", "object") and n.id not in allowed)


@pytest.fixture(scope="module", params=SCENES, ids=[s for s, _ in SCENES])
def case(request):
    scene, task = _load(*request.param)
    return scene, task, build_navmap(scene)


def test_free_arrays_equals_a_per_box_overlap_loop(case):
    scene, _, _ = case
    rng = random.Random(3)
    objs = [n for n in scene.nodes() if n.box is not None and n.kind == "object"]
    boxes, allowed = [], {objs[0].id, scene.parent(objs[0].id)}
    for n in rng.sample(objs, min(12, len(objs))):  # boxes around real objects: many touch one
        for _ in range(8):
            c = tuple(n.box.center[i] + rng.uniform(-0.3, 0.3) for i in range(3))
            boxes.append(Box(c, tuple(rng.uniform(0.02, 0.5) for _ in range(3))))
    boxes.append(Box(objs[1].box.center, objs[1].box.size))  # exactly on an object
    got = Occupied(scene).free_many(boxes, allowed)
    want = [_free(scene, b, allowed) for b in boxes]
    assert got.tolist() == want
    assert 0 < sum(want) < len(want)  # neither all free nor all occupied: the case is not vacuous
    assert Occupied(scene).free_arrays(np.empty((0, 3)), np.empty((0, 3)), set()).shape == (0,)


def test_bridge_candidates_rest_on_both_supports_with_their_centre_over_the_gap(case):
    """Every instability bridge, checked from its boxes alone: the prop stands on the child's surface,
    free, its top within HEIGHT_TOL of the child's, GAP from the child's far side; the plank lies flat
    on both tops, on each by at least OVERLAP, its centre of mass over the gap (on neither top face)."""
    from epog_cli.executor.inject_unstable import GAP, HEIGHT_TOL, OVERLAP, candidates

    scene, task, nav = case
    assets = obstacle_assets(task)
    made = [make() for make in candidates(scene, nav, task, assets, "inj|0")]
    assert made, "a paper scene offers at least one bridge"
    for ob in made:
        t, r = ob.parent, ob.companion_parent
        tb, rb = scene.node(t).box, scene.node(r).box
        plank, prop = ob.node.box, ob.companions[0].box
        assert scene.parent(t) == r and ob.action == f"Pick({t}, {r})" and ob.purpose == "unstable"
        assert abs(prop.bottom - tb.bottom) < 1e-9 and abs(prop.top - tb.top) <= HEIGHT_TOL + 1e-9
        x0, y0, x1, y1 = prop.footprint()
        rx0, ry0, rx1, ry1 = rb.footprint()
        assert (rx0 <= x0 and x1 <= rx1 and ry0 <= y0 and y1 <= ry1) or scene.node(r).parts
        assert _free(scene, prop, {r, *scene.ancestors(r)})
        assert _free(scene, plank, {t, r, *scene.ancestors(r)})
        axis = 0 if abs(prop.center[0] - tb.center[0]) > abs(prop.center[1] - tb.center[1]) else 1
        gap_lo = min(tb.center[axis] + tb.size[axis] / 2, prop.center[axis] + prop.size[axis] / 2)
        gap_hi = max(tb.center[axis] - tb.size[axis] / 2, prop.center[axis] - prop.size[axis] / 2)
        assert abs((gap_hi - gap_lo) - GAP) < 1e-9
        assert gap_lo < plank.center[axis] < gap_hi  # the centre of mass is over the gap
        lo, hi = plank.center[axis] - plank.size[axis] / 2, plank.center[axis] + plank.size[axis] / 2
        on_t = min(hi, tb.center[axis] + tb.size[axis] / 2) - max(lo, tb.center[axis] - tb.size[axis] / 2)
        on_p = min(hi, prop.center[axis] + prop.size[axis] / 2) - max(lo, prop.center[axis] - prop.size[axis] / 2)
        assert on_t >= OVERLAP - 1e-9 and on_p >= OVERLAP - 1e-9
        assert abs(plank.bottom - (max(tb.top, prop.top) + 0.001)) < 1e-9
        assert plank.size[2] == min(plank.size)  # lying flat


def test_box_candidates_equal_a_per_asset_loop(case):
    scene, task, _ = case
    assets = box_assets(task)
    if not assets:
        pytest.skip("the task uses Box itself")
    wall = ExecutorConfig().wall_m
    want = []
    for t in _targets_on_receptacles(scene, task):
        tb, rec = scene.node(t).box, scene.parent(t)
        rb = scene.node(rec).box
        for a in assets:
            for yaw90 in (False, True):
                x, up, z = a.size_xyz
                dx, dy, dz = (z, x, up) if yaw90 else (x, z, up)
                w = min(wall, dx / 10, dy / 10, dz / 10)
                if not (dx - 2 * w >= tb.size[0] + 0.02 and dy - 2 * w >= tb.size[1] + 0.02
                        and dz - 2 * w >= tb.size[2] + 0.01):
                    continue
                x0, y0, x1, y1 = rb.footprint()
                if not (x0 <= tb.center[0] - dx / 2 and tb.center[0] + dx / 2 <= x1
                        and y0 <= tb.center[1] - dy / 2 and tb.center[1] + dy / 2 <= y1):
                    continue
                box = Box((tb.center[0], tb.center[1], rb.top + dz / 2 + 0.001), (dx, dy, dz))
                if _free(scene, box, {rec, t, *scene.ancestors(rec)}):
                    inside = Box((tb.center[0], tb.center[1], inner_floor(box, wall) + tb.size[2] / 2 + 0.001),
                                 tb.size, tb.yaw)
                    want.append((t, rec, a.asset_id, box, inside))
                    break
    found = list(access_candidates(scene, task, assets, f"{BOX_TYPE}|inj|0", wall, Occupied(scene).free_arrays))
    got = [(o.moves[0][0], o.parent, o.node.asset_id, o.node.box, o.moves[0][1]) for o in found]
    assert got == want and want
    assert [o.action for o in found] == [f"Pick({t}, {BOX_TYPE}|inj|0)" for t, *_ in want]


def _targets_on_receptacles(scene, task) -> list[str]:
    """Goal children standing on (not in) a receptacle, childless, not enclosed: brute force."""
    out = []
    for cat in task.movable():
        for n in scene.nodes():
            rec = scene.parent(n.id)
            if (n.category == cat and n.pickupable and n.box is not None and not scene.children(n.id)
                    and rec is not None and scene.node(rec).kind == "receptacle"
                    and scene.relation(n.id) == "on" and scene.enclosing_container(n.id) is None):
                out.append(n.id)
    return out


def test_coverage_from_some_poses_equals_those_columns_of_all(case):
    scene, task, nav = case
    cfg = ExecutorConfig()
    rng = np.random.default_rng(2)
    checked = 0
    for t in _targets(scene, task):
        boxes = {i: scene.node(i).box for i in scene.subtree(t) if scene.node(i).box is not None}
        poses = reach_poses(nav, scene, t, boxes[t], cfg.reach_m)
        if len(poses) < 2:
            continue
        sight = Sight(scene, t, boxes, poses, cfg)
        tb = boxes[t]
        cands = [Box(tuple(tb.center[i] + rng.uniform(-0.3, 0.3) for i in range(3)),
                     tuple(rng.uniform(0.05, 0.3, 3).tolist())) for _ in range(30)]
        idx = sorted(rng.choice(len(poses), size=max(1, len(poses) // 2), replace=False).tolist())
        c = np.array([b.center for b in cands])
        h = np.array([b.size for b in cands]) / 2
        fixed = cands[:1]
        full = sight.coverage(fixed, cands)
        assert sight.coverage_at(idx, fixed, c - h, c + h).tolist() == full[:, idx].tolist()
        checked += 1
    assert checked
