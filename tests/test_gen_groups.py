"""The generator's ProcTHOR asset groups and placement rules: tucked chairs, a television on its stand,
pillows at a bed's head, paintings on the walls, receptacle surfaces, flush neighbours, hemmed-in pieces,
and the small-object sampler's spawn rule (against a count done here, not by the generator's code)."""

from __future__ import annotations

import math
import random

import pytest

from epog_cli.scene import gen_build as gb
from epog_cli.scene import gen_furnish as gf
from epog_cli.scene import gen_groups as gg
from epog_cli.scene import gen_plan as gp
from epog_cli.scene import gen_small as gs
from epog_cli.scene import generator as gen
from epog_cli.scene.floorgrid import Rect, room_walkable
from epog_cli.scene.model import Box, Node, Scene


@pytest.fixture(scope="module")
def houses():
    return [gen.generate_house(seed, i) for seed, i in ((0, 0), (1, 3), (7, 2), (42, 5), (9, 9), (3, 1), (5, 5), (8, 8))]


def _fp(n) -> Rect:
    return Rect(*n.box.footprint())


def _room_rect(h, room_id) -> Rect:
    poly = h.node(room_id).polygon
    return Rect(min(p[0] for p in poly), min(p[1] for p in poly), max(p[0] for p in poly), max(p[1] for p in poly))


def test_chairs_face_and_tuck_under_their_table(houses):
    seen = 0
    for h in houses:
        for t in [n for n in h.receptacles() if n.category in ("DiningTable", "Desk")]:
            tb = _fp(t)
            for c in [n for n in h.receptacles(t.room) if n.category == "Chair" and _fp(n).overlaps(tb)]:
                cx, cy = c.box.center[:2]
                deep = tb.grow(-(gp.TUCK_M + gp.CHAIR_DTUCK))  # its centre at most the deepest tuck under the top
                assert not (deep.x0 < cx < deep.x1 and deep.y0 < cy < deep.y1), c.id
                depth = min(_fp(c).x1, tb.x1) - max(_fp(c).x0, tb.x0), min(_fp(c).y1, tb.y1) - max(_fp(c).y0, tb.y0)
                assert 0 < min(depth) <= gp.TUCK_M + gp.CHAIR_DTUCK + 0.35, (c.id, depth)  # turned by <= 27 deg
                if c.parts:  # a turned chair keeps the importer's turned box
                    assert len(c.parts) == 1 and abs(((c.parts[0].yaw + 45) % 90) - 45) <= gp.CHAIR_DTHETA + 1e-6
                seen += 1
    assert seen >= 5


def test_television_stands_in_the_middle_of_its_stand(houses):
    seen = 0
    for h in houses:
        for tv in h.by_category("Television"):
            stand = h.node(h.parent(tv.id))
            assert stand.category == "TVStand" and tv.kind == "object" and not tv.pickupable
            assert math.isclose(tv.box.center[0], stand.box.center[0]) and math.isclose(tv.box.center[1], stand.box.center[1])
            assert math.isclose(tv.box.bottom, stand.box.top, abs_tol=1e-5)
            seen += 1
    assert seen >= 2


def test_pillows_of_the_group_lie_at_the_head_of_the_bed():
    h = Scene.empty("t/x", source={})
    h.add(Node("room|1", "Bedroom", "room", 1, polygon=((0, 0), (5, 0), (5, 5), (0, 5))), None, "on")
    bed = Node("Bed|1|0", "Bed", "receptacle", 2, room="room|1", box=Box((2.5, 1.05, 0.3), (1.6, 2.1, 0.6), 0.0),
               supports=True, asset_id="Bed_1")
    h.add(bed, "room|1", "on")
    room = gb._Room("room|1", "Bedroom", Rect(0, 0, 5, 5), counter=1)
    b = gb._Build(h, random.Random(0), {"Bedroom": room}, {"room|1": room.rect}, (), {}, {}, frozenset(), frozenset())
    two = gg.put_pillows(b, room, bed, "S", 2)
    assert len(two) == 2
    for p in two:  # head on the south wall: centred PILLOW_FROM_HEAD_M (or half a pillow) from it
        assert math.isclose(p.box.center[1], max(gp.PILLOW_FROM_HEAD_M, p.box.size[1] / 2 + 0.02))
        assert math.isclose(p.box.bottom, bed.box.top, abs_tol=1e-5)
    left, right = sorted(two, key=lambda p: p.box.center[0])  # at the bed's edges (x 1.7 .. 3.3), 5 cm in
    assert math.isclose(left.box.footprint()[0], 1.7 + 0.05, abs_tol=1e-5)
    assert math.isclose(right.box.footprint()[2], 3.3 - 0.05, abs_tol=1e-5)


def test_paintings_hang_on_walls_no_asset_twice_never_over_tall_furniture(houses):
    seen = 0
    for h in houses:
        ps = h.by_category("Painting")
        assert len({p.asset_id for p in ps}) == len(ps)
        for p in ps:
            r = _room_rect(h, p.room)
            fp = _fp(p)
            assert any(abs(a - b) < 1e-6 for a, b in ((fp.x0, r.x0), (fp.x1, r.x1), (fp.y0, r.y0), (fp.y1, r.y1)))
            assert gp.PAINTING_Z[0] <= p.box.center[2] <= gp.PAINTING_Z[1] and not p.supports
            for n in h.receptacles(p.room):
                if n.category != "Painting" and _fp(n).overlaps(fp.grow(0.01)):
                    assert n.box.top <= gp.NO_PAINTINGS_ABOVE_M and p.box.bottom > n.box.top, (p.id, n.id)
            seen += 1
    assert seen >= 8


def test_surfaces_toilet_tank_sink_rim_and_sofa_seat(houses):
    """Small objects stand on the receptacle surface SURFACE names (depth share from the wall side)."""
    counted = 0
    for h in houses:
        for host in h.receptacles():
            if host.parts or host.container or host.category not in gp.SURFACE:
                continue
            (d0, d1), _ = gp.SURFACE[host.category]
            fp, yaw = _fp(host), host.box.yaw
            for c in h.children(host.id):
                if host.category == "Sink" and h.node(c).category == "Faucet":
                    continue
                cx, cy = h.node(c).box.center[:2]
                share = {0.0: (cy - fp.y0) / fp.h, 180.0: (fp.y1 - cy) / fp.h,
                         90.0: (cx - fp.x0) / fp.w, 270.0: (fp.x1 - cx) / fp.w}[yaw]
                assert d0 - 1e-6 <= share <= d1 + 1e-6, (c, host.id, share)
                counted += 1
    assert counted >= 5


def test_flush_offset_sets_a_piece_five_cm_beside_a_neighbour():
    b = gb._Build(Scene.empty("t/x", source={}), random.Random(1), {}, {}, (), {}, {}, frozenset(), frozenset())
    rect = Rect(0, 0, 6, 4)
    there = [Rect(2.0, 0.0, 3.0, 0.6), Rect(0.0, 1.0, 0.5, 2.0)]  # one on the south wall, one on the west
    got = {gf._flush_offset(b, rect, "S", 1.2, there, 9.9) for _ in range(40)}
    assert got == {round(3.0 + 0.051, 6), round(2.0 - 0.051 - 1.2, 6)}
    assert gf._flush_offset(b, rect, "N", 1.2, there, 9.9) == 9.9  # nothing on that wall


def test_a_loose_piece_may_be_hemmed_in_an_anchor_may_not():
    rect = Rect(0, 0, 4, 4)
    pocket = Rect(1.5, 0.0, 2.5, 0.6)                      # against the south wall
    walls = [Rect(1.0, 0.0, 1.45, 1.4), Rect(2.55, 0.0, 3.0, 1.4), Rect(1.0, 0.65, 3.0, 1.4)]  # boxed in around it
    assert not room_walkable(rect, (), [pocket, *walls])
    assert room_walkable(rect, (), [pocket, *walls], boxed_in_ok=[pocket])


def test_generated_hemmed_in_pieces_are_never_anchors(houses):
    from epog_cli.scene.navigation import build_navmap
    anchors = {c for cs in gp.ANCHORS.values() for c in cs}
    for h in houses:
        for note in build_navmap(h).notes:
            assert h.node(note.split()[1]).category not in anchors, note


def test_spawn_rule_matches_a_direct_count():
    """populate's draw (p + parent bias + child bias + house bias) against the same rule counted
    here over a host with one object type, many times."""
    host = Node("Desk|1|0", "Desk", "receptacle", 2, room="room|1", box=Box((2.0, 0.4, 0.375), (3.0, 0.8, 0.75), 0.0),
                supports=True, asset_id="Desk_311_1")
    p = gp.receptacle_prior("Desk")["Book"]
    want = min(1.0, p + gp.PARENT_BIAS.get("Desk", gp.DEFAULT_PARENT_BIAS) + gp.CHILD_BIAS.get("Book", 0.0) - 0.1)
    spawned = 0
    runs = 400
    for k in range(runs):
        s = Scene.empty("t/x", source={})
        s.add(Node("room|1", "Bedroom", "room", 1, polygon=((0, 0), (5, 0), (5, 5), (0, 5))), None, "on")
        s.add(host, "room|1", "on")
        room = gb._Room("room|1", "Bedroom", Rect(0, 0, 5, 5), counter=1)
        b = gb._Build(s, random.Random(k), {"Bedroom": room}, {"room|1": room.rect}, (), {}, {}, frozenset(),
                      frozenset(), house_bias=-0.1)
        placed = gs.populate(b, room, host)
        spawned += any(n.category == "Book" for n in placed)
    assert abs(spawned / runs - want) < 0.08, (spawned / runs, want)


def test_paper_set_lies_within_a_quarter_of_the_real_houses_on_every_share():
    from pathlib import Path

    from epog_cli.executor.probe import probe_scene
    from epog_cli.scene.stats import load_set, set_stats, within

    real_dir = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "procthor-houses"
    ours = set_stats(load_set("paper")[1], probe_scene)
    real = set_stats(load_set(str(real_dir))[1], probe_scene)
    res = within(ours, real)
    assert all(res.values()), {k: (getattr(ours, k), getattr(real, k)) for k, ok in res.items() if not ok}
    for k in ("objects_per_house", "receptacles_per_house", "nodes_per_house", "floor_area_m2_per_house"):
        assert abs(getattr(ours, k) - getattr(real, k)) <= 0.15 * getattr(real, k), k
