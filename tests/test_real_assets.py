"""Real ProcTHOR assets (DESIGN.md §3 "Real assets to get right"), on the 14 shared houses."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from epog_cli.scene.assets import assets, load_database, pickupable_types
from epog_cli.scene.procthor import house_to_scene


@pytest.fixture(scope="module")
def real_scenes(shared_houses):
    return {h.stem: house_to_scene(json.loads(h.read_text()), h.stem, str(h)) for h in shared_houses}


# ---- pickupability ---------------------------------------------------------------------------
def test_pickupable_types_agree_with_procthors_own_category_flags():
    # an independent source: ProcTHOR's placement annotations flag each category isPickupable
    flags = load_database("placement-annotations.json")["isPickupable"]
    assert pickupable_types() == {t for t, v in flags.items() if v}
    assert {"Fork", "RemoteControl", "Laptop", "Pencil", "Plate"} <= pickupable_types()
    assert not {"Microwave", "CoffeeMachine", "Television", "DeskLamp", "Sofa"} & pickupable_types()


def test_robothor_assets_follow_their_category_not_their_mark():
    robo = [a for a in assets().values() if a.asset_id.startswith("RoboTHOR_")]
    assert robo and not any(a.marked_pickup for a in robo)  # the database's flaw this fixes
    fork = next(a for a in robo if a.object_type == "Fork")
    sofa = next(a for a in robo if a.object_type == "Sofa")
    assert fork.pickupable and not sofa.pickupable
    for a in assets().values():
        if a.ithor:  # iTHOR assets keep their mark
            assert a.pickupable == a.marked_pickup, a.asset_id


def test_real_objects_are_pickupable_by_what_they_are(real_scenes):
    flags = load_database("placement-annotations.json")["isPickupable"]
    robo_objects = Counter()
    for scene in real_scenes.values():
        for n in scene.objects():
            assert n.pickupable == bool(flags[n.category]), (scene.id, n.id, n.category)
            if n.asset_id.startswith("RoboTHOR_") and n.pickupable:
                robo_objects[n.category] += 1
    # goal objects of the tasks among them (measured on the 14 houses)
    assert {"Fork", "RemoteControl", "Laptop", "Pencil"} <= set(robo_objects)
    assert sum(robo_objects.values()) == 55
