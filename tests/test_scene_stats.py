"""`epog scenes stats`: the counts on a hand-checked house, the pooled shares, the geometric probe
(reach, blocking from the default approach), and the command over scene files and ProcTHOR houses."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_executor import COUNTER, add_object, two_rooms  # noqa: E402

from epog_cli.commands.scenes import app  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402
from epog_cli.executor.probe import probe_scene  # noqa: E402
from epog_cli.scene.io import save_scene  # noqa: E402
from epog_cli.scene.stats import (HouseStats, Probe, house_stats, is_lu_counter, polygon_area, summarise,  # noqa: E402
                                  within)

SHARED_HOUSES = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "procthor-houses"


def test_polygon_area_and_lu_counters():
    assert polygon_area(((0, 0), (4, 0), (4, 4), (0, 4))) == 16.0
    assert polygon_area(((0, 0), (2, 0), (0, 3))) == 3.0 and polygon_area(None) == 0.0
    from epog_cli.scene.model import Node
    lu = [is_lu_counter(Node("c", "CounterTop", "receptacle", 2, asset_id=a))
          for a in ("Countertop_L_6x6", "Countertop_C_8x4", "Countertop_I_4x2", None)]
    assert lu == [True, True, False, False]


def test_house_counts_on_the_two_room_house():
    h = house_stats(two_rooms())
    assert (h.rooms, h.receptacles, h.objects, h.nodes) == (2, 3, 4, 9)
    assert h.floor_area_m2 == 32.0 and h.containers == 1 and h.in_container == 1 and h.not_pickupable == 0


def test_shares_are_pooled_over_the_objects_of_the_set():
    a = HouseStats(4, 10, 10, 24, 50.0, 2, 1, 2, 1, Probe(10, 1, 2, 1))
    b = HouseStats(4, 10, 30, 44, 70.0, 4, 3, 2, 0, Probe(30, 0, 2, 0))
    s = summarise([a, b])
    assert s.houses == 2 and s.containers_per_house == 3.0 and s.lu_counters_per_house == 0.5
    assert (s.in_container_share, s.not_pickupable_share) == (0.1, 0.1)
    assert (s.out_of_reach_share, s.blocked_share, s.blocked_by_fixed_share) == (1 / 40, 0.1, 1 / 40)
    near = summarise([a, b])
    assert all(within(near, s).values())
    far = summarise([HouseStats(4, 10, 40, 54, 60.0, 9, 4, 4, 0, Probe(40, 1, 4, 1))] * 2)
    res = within(far, s)
    assert not res["containers_per_house"] and not res["lu_counters_per_house"] and res["in_container_share"]


def test_probe_counts_a_blocked_object_and_skips_the_closed_fridge():
    s = two_rooms()
    clean = probe_scene(s)
    assert clean.objects == 3 and clean.out_of_reach == 0 and clean.blocked == 0  # the apple is in the closed fridge
    add_object(s, "Statue|x|1", COUNTER, (1.5, 3.365, 1.005), (0.27, 0.13, 0.21))  # in front of the bread
    got = probe_scene(s)
    assert got.objects == 4 and got.blocked >= 1 and got.blocked_by_fixed == 0
    s2 = two_rooms()
    from epog_cli.scene.model import Box, Node
    s2.add(Node("CoffeeMachine|x|1", "CoffeeMachine", "object", 3, room="room|1",
                box=Box((1.5, 3.365, 1.005), (0.27, 0.13, 0.21)), pickupable=False), parent=COUNTER)
    fixed = probe_scene(s2)
    assert fixed.blocked >= 1 and fixed.blocked_by_fixed >= 1


def test_stats_command_reads_scene_files_and_procthor_houses(tmp_path):
    runner = CliRunner()
    ours = tmp_path / "ours"
    ours.mkdir()
    save_scene(two_rooms(), ours / "two_rooms.json")
    real = tmp_path / "real"
    real.mkdir()
    shutil.copy(SHARED_HOUSES / "house_0.json", real / "house_0.json")
    res = runner.invoke(app, ["stats", str(ours), str(real), "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert set(data) == {"ours", "real"}
    keys = {"houses", "containers_per_house", "in_container_share", "not_pickupable_share", "out_of_reach_share",
            "blocked_share", "blocked_by_fixed_share", "lu_counters_per_house"}
    assert keys <= set(data["ours"]) and data["ours"]["houses"] == 1 and data["ours"]["in_container_share"] == 0.25
    assert data["real"]["houses"] == 1 and data["real"]["objects_per_house"] > 10
    bad = runner.invoke(app, ["stats", str(tmp_path / "nope")])
    assert isinstance(bad.exception, UserError)
    with pytest.raises(UserError):
        from epog_cli.scene.stats import load_set
        load_set(str(tmp_path / "missing"))
