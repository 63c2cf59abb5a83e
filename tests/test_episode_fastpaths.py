"""The episode's fast paths (issue 12) give the answers of plain re-computations that share no
code with them: memoised reach and place candidates, the one-walk observation and a room's
objects (``Scene.room_walk``), the graph copy, the parking search's numpy prefilter, the placed
subtree's boxes."""

from __future__ import annotations

import math

import networkx as nx
import pytest



from epog_cli.executor import worldview

from epog_cli.executor import check_place

from epog_cli.executor import check_lift
from epog_cli.executor import parking  # noqa: E402
from epog_cli.executor.config import ExecutorConfig  # noqa: E402
from epog_cli.executor.geometry import boxes_at, subtree_boxes, subtree_offsets  # noqa: E402
from epog_cli.scene.reach import approach_poses, footprint_gap, poses_in_reach  # noqa: E402
from epog_cli.executor.observe import observation, seen_node  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.belief import _searched_places  # noqa: E402
from epog_cli.planning.primitives import Action, SeenNode  # noqa: E402
from epog_cli.scene.model import Box, Node, Scene  # noqa: E402
from epog_cli.scene.navigation import build_navmap, place_of  # noqa: E402

from test_executor import BREAD, COUNTER, FORK, FRIDGE, PLATE, add_object, two_rooms  # noqa: E402


def _brute_visible(scene, room):
    """The observation rule node by node: room, its receptacles, its objects not in a closed container."""
    out = []
    for n in scene.nodes():
        if n.id == room or n.kind not in ("receptacle", "object") or scene.room_of(n.id) != room:
            continue
        hidden, child = False, n.id
        for p in scene.ancestors(n.id):
            if scene.graph.edges[p, child]["relation"] == "in" and scene.node(p).open is False:
                hidden = True
            child = p
        if n.kind == "receptacle" or not hidden:
            out.append(n.id)
    return [room, *sorted(out)]


def test_observation_equals_the_rule_node_by_node_with_the_fridge_shut_and_open():
    scene = two_rooms()
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1") as w:
        for opened in (False, True):
            if opened:
                w.step(Action("Open", FRIDGE))
            s = w.scene
            obs = observation(s, w.robot_place, "room|1", None)
            assert [n.id for n in obs.seen] == _brute_visible(s, "room|1")
            for sn in obs.seen:
                n = s.node(sn.id)
                assert sn == SeenNode(n.id, n.category, s.parent(n.id) or "", s.relation(n.id) or "on",
                                      n.open, n.pickupable, n.container, n.box)
            assert (APPLE_IN_FRIDGE in {n.id for n in obs.seen}) == opened
        assert seen_node(w.scene, FORK) is seen_node(w.scene, FORK)  # equal values share an instance


APPLE_IN_FRIDGE = "Apple|1|3"


def _state(scene):
    """Everything a scene's graph holds, in its orders: nodes with attributes, edges with
    relations, each node's predecessors."""
    g = scene.graph
    return (list(g.nodes(data=True)), list(g.edges(data=True)), {v: list(g.pred[v]) for v in g})


def _changes(scene):
    """Change ``scene`` every way a scene changes (its own methods); return the scene."""
    scene.move(BREAD, PLATE, "on")
    scene.replace_node(Node(id=FORK, category="Fork", kind="object", level=3))
    scene.add(Node(id="Cup|1|9", category="Cup", kind="object", level=3), COUNTER, "on")
    scene.remove(PLATE)
    scene.source["x"] = {"y": [1]}
    return scene


@pytest.mark.parametrize("changed", ["copy", "original"])
def test_a_copy_shares_nothing_a_change_can_reach(changed):
    scene = two_rooms()
    before = _state(scene)
    c = scene.copy()
    assert _state(c) == before and c.source == scene.source and c.source is not scene.source
    target, other = (c, scene) if changed == "copy" else (scene, c)
    _changes(target)
    assert _state(other) == before and "x" not in other.source
    ref = _changes(Scene("ref", two_rooms().graph.copy(), source={}))  # networkx's own deep copy
    assert _state(target) == _state(ref)
    assert PLATE not in target and BREAD not in target and "Cup|1|9" in target.subtree(COUNTER)
    assert other.parent(BREAD) == COUNTER and other.node(FORK).box is not None
    g = target.graph
    assert g._succ is g._adj and all(g._pred[v][u] is g._adj[u][v] for u, v in g.edges)
    # a copy of the changed one changes independently again
    cc = target.copy()
    cc.move(FORK, "room|1", "on")
    assert target.parent(FORK) == COUNTER and cc.parent(FORK) == "room|1"


def test_reach_memo_answers_what_the_plain_filter_does_and_follows_a_moved_node():
    scene = two_rooms()
    nav = build_navmap(scene)
    for node in (BREAD, FORK, COUNTER, PLATE):
        n = scene.node(node)
        plain = [ap for ap in approach_poses(nav, place_of(scene, node), n.box.center[:2])
                 if footprint_gap(n.solid_parts(), ap) <= 0.9]
        assert poses_in_reach(scene, nav, node, 0.9) == plain
        got = poses_in_reach(scene, nav, node, 0.9)
        got.clear()  # a caller's list is its own
        assert poses_in_reach(scene, nav, node, 0.9) == plain
    far = Box((scene.node(COUNTER).box.center[0] + 5.0, *scene.node(BREAD).box.center[1:]), scene.node(BREAD).box.size)
    from dataclasses import replace
    scene.replace_node(replace(scene.node(BREAD), box=far))
    assert poses_in_reach(scene, nav, BREAD, 0.9) == []


def _brute_candidates(w, x, y, ap):
    """The candidate centres straight from the module doc: a grid on the shrunk top face per
    yaw, plus the face's point nearest the base, within reach, farthest first."""
    cfg, yb = w.cfg, w.scene.node(y).box
    x0, y0, x1, y1 = yb.footprint()
    m, n = cfg.secure_margin_m + 0.001, cfg.place_grid  # the doc: 1 mm inside the secure part
    out = set()
    for yaw90 in (False, True):
        mx, my = min(m, (x1 - x0) / 2), min(m, (y1 - y0) / 2)
        f = (x0 + mx, y0 + my, x1 - mx, y1 - my)
        pts = {(round(f[0] + (f[2] - f[0]) * i / (n - 1), 6), round(f[1] + (f[3] - f[1]) * j / (n - 1), 6))
               for i in range(n) for j in range(n)}
        pts.add((round(min(max(ap[0], f[0]), f[2]), 6), round(min(max(ap[1], f[1]), f[3]), 6)))
        for pt in pts:
            d = math.hypot(pt[0] - ap[0], pt[1] - ap[1])
            if d <= cfg.reach_m:
                out.add((-round(d, 6), yaw90, pt))
    return sorted(out)


def test_place_candidates_match_the_doc_and_the_boxes_match_subtree_boxes():
    scene = two_rooms()
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1") as w:
        for ap in worldview.poses_in_reach(w, COUNTER)[:3]:
            assert list(check_place._candidates(w, ap, check_place._spots(w, PLATE, COUNTER))) == _brute_candidates(w, PLATE, COUNTER, ap)
        add_object(w.scene, "Apple|x|9", PLATE, (*w.scene.node(PLATE).box.center[:2], 1.0), (0.08, 0.08, 0.08))
        for yaw90 in (False, True):
            ref = subtree_boxes(w.scene, PLATE, (1.25, 3.5, 0.95), yaw90)
            got = boxes_at(subtree_offsets(w.scene, PLATE), (1.25, 3.5, 0.95), yaw90)
            assert got == ref and list(got) == list(ref) and len(got) == 2


def test_parking_prefilter_keeps_every_cell_the_exact_test_could_keep():
    scene = two_rooms()
    nav = build_navmap(scene)
    cfg = ExecutorConfig()
    for ri, room in enumerate(nav.rooms):
        sx, sy = nav.point(room)
        rows, cols = nav.shape
        brute = [(r, c) for r in range(rows) for c in range(cols)
                 if nav.room_grid[r, c] == ri and nav.free[r, c]
                 and math.hypot(nav.center((r, c))[0] - sx, nav.center((r, c))[1] - sy) <= cfg.reach_m - 0.1]
        near = parking._near_cells(nav, ri, (sx, sy), cfg.reach_m - 0.1)
        assert set(brute) <= set(near) and near == sorted(near) and brute


def test_searched_places_of_a_room_cover_its_open_places():
    scene = two_rooms()
    nav = build_navmap(scene)
    with World(scene, nav, start_room="room|1") as w:
        s = w.scene
        got = _searched_places(s, ["room|1"])
        places = [n.id for n in s.nodes() if n.kind == "receptacle" and n.room == "room|1"]
        want = {i for i in places if s.node(i).open is not False}
        assert got == want and FRIDGE not in got and COUNTER in got and "room|1" not in got
        w.step(Action("Open", FRIDGE))
        assert _searched_places(w.scene, ["room|1"]) == want | {FRIDGE, "room|1"}


def _queries(scene):
    """The memoised queries of a scene, answered afresh by plain loops over its graph."""
    g = scene.graph
    nodes = sorted((d["node"] for d in g._node.values()), key=lambda n: n.id)
    return {"nodes": nodes, "objects": [n for n in nodes if n.kind == "object"],
            "recs": [n for n in nodes if n.kind == "receptacle" and n.room == "room|1"],
            "plates": [n for n in nodes if n.category == "Plate"],
            "visible": _brute_visible(scene, "room|1")}


def _memoised(scene):
    return {"nodes": scene.nodes(), "objects": scene.objects(), "recs": scene.receptacles("room|1"),
            "plates": scene.by_category("Plate"),
            "visible": [s.id for s in observation(scene, "room|1", "room|1", None).seen]}


def test_remembered_queries_follow_every_change_and_a_copy_keeps_its_own():
    scene = two_rooms()
    assert _memoised(scene) == _queries(scene)
    c = scene.copy()
    steps = [lambda s: s.add(Node(id="Plate|1|8", category="Plate", kind="object", level=3, room="room|1",
                                  box=Box((1.0, 3.6, 0.91), (0.2, 0.2, 0.02))), COUNTER, "on"),
             lambda s: s.move(BREAD, "Plate|1|8", "on"),
             lambda s: s.replace_node(Node(id=FRIDGE, category="Fridge", kind="receptacle", level=2, room="room|1",
                                           box=s.node(FRIDGE).box, supports=True, container=True, open=True)),
             lambda s: s.remove(PLATE)]
    for step in steps:
        before = _queries(scene)
        step(c)
        assert _memoised(c) == _queries(c)
        assert _memoised(scene) == _queries(scene) == before  # the original keeps its answers
    assert "Apple|1|3" in _memoised(c)["visible"] and "Apple|1|3" not in _memoised(scene)["visible"]
    got = c.nodes()
    got.clear()  # a caller's list is its own
    assert c.nodes() == _queries(c)["nodes"]


def test_parking_block_test_by_prefix_sums_equals_the_block_scan():
    scene = two_rooms()
    nav = build_navmap(scene)
    rows, cols = nav.shape
    for ri in range(len(nav.rooms)):
        sums = parking._free_sums(nav, ri)
        n_true = 0
        for r in range(rows):
            for c in range(cols):
                cx, cy = nav.center((r, c))
                for half in (0.1, 0.2, 0.25, 0.3, 0.45):
                    want = parking._cells_free(nav, ri, cx, cy, half)
                    assert parking._cells_free(nav, ri, cx, cy, half, sums) == want
                    n_true += want
        assert n_true > 0


def _brute_room_nodes(scene, room):
    """The nodes whose ``room_of`` is ``room`` (the room aside), each with its parent and relation."""
    return {n.id: (scene.parent(n.id), scene.relation(n.id)) for n in scene.nodes()
            if n.id != room and scene.room_of(n.id) == room}


def _brute_enclosed(scene, nid):
    """Whether a closed container holds ``nid`` (an ``in`` edge from a closed node on its way up)."""
    chain = [nid, *scene.ancestors(nid)]
    return any(scene.relation(c) == "in" and scene.node(p).open is False for c, p in zip(chain, chain[1:]))


def _nested_scene():
    """A real ProcTHOR house with a closed Box (holding an apple) in its first room's first
    receptacle, and a room hung under another receptacle (which cuts the walk off there)."""
    from test_real_house_feasibility import real_house
    s = real_house("house_0")
    rooms = [r.id for r in s.rooms()]
    recs = [r.id for r in s.receptacles(rooms[0])]
    add_object(s, "Box|w|1", recs[0], (0.0, 0.0, 1.0), (0.3, 0.3, 0.3), container=True, open=False)
    add_object(s, "Apple|w|1", "Box|w|1", (0.0, 0.0, 1.0), (0.1, 0.1, 0.1), relation="in")
    s.add(Node("room|w", "Bathroom", "room", 3, room="room|w"), parent=recs[-1])
    add_object(s, "Soap|w|1", "room|w", (0.0, 0.0, 0.5), (0.1, 0.1, 0.1))
    return s


def test_room_walk_yields_exactly_the_nodes_of_the_room_parents_first_and_both_callers_agree():
    s = _nested_scene()
    for room in [r.id for r in s.rooms()]:
        walked = [(par, c, rel) for c, _, par, rel, _ in s.room_walk(room)]
        want = _brute_room_nodes(s, room)
        assert {c: (par, rel) for par, c, rel in walked} == want and len(walked) == len(want)
        assert {c: hidden for c, hidden, *_ in s.room_walk(room)} == {c: _brute_enclosed(s, c) for c in want}
        seen = {room}
        for par, c, _ in walked:  # every parent comes before its children
            assert par in seen
            seen.add(c)
        assert [n.id for n in check_lift._find_objects_in(s, room)] == sorted(
            i for i in want if s.node(i).kind == "object")
        assert [n.id for n in observation(s, room, room, None).seen] == _brute_visible(s, room)
    first = s.rooms()[0].id  # the fixture's own guards: the nested room is cut off, the Box hides the Apple
    assert "Soap|w|1" not in _brute_room_nodes(s, first) and "room|w" not in _brute_room_nodes(s, first)
    assert "Apple|w|1" in _brute_room_nodes(s, first)
    assert "Apple|w|1" not in _brute_visible(s, first)  # hidden in the closed Box


@pytest.mark.parametrize("query", ["parent", "relation", "children", "subtree", "ancestors", "room_of"])
def test_a_query_about_an_unknown_node_fails_as_the_networkx_view_does(query):
    scene = two_rooms()
    with pytest.raises(nx.NetworkXError) as ref:
        scene.graph.predecessors("Nowhere|9")
    with pytest.raises(nx.NetworkXError) as got:
        getattr(scene, query)("Nowhere|9")
    assert str(got.value) == str(ref.value) == "The node Nowhere|9 is not in the digraph."
