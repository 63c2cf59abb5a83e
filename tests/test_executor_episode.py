"""Scripted plans on a real ProcTHOR house and on a generated house: the goal is reached in the
PyBullet executor; with injected obstacles the same plan fails with the injected type; repairs
through the parking place succeed; everything is reproducible from the seed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest


from epog_cli.executor.inject import plan_obstacles  # noqa: E402
from epog_cli.executor.world import World  # noqa: E402
from epog_cli.planning.primitives import Action, parse_action  # noqa: E402
from epog_cli.scene.navigation import build_navmap  # noqa: E402
from epog_cli.scene.tasks import Task, start_room  # noqa: E402

HOUSES = Path(__file__).resolve().parents[2] / "shared" / "data" / "procthor-houses"
TASKS = Path(__file__).resolve().parents[1] / "epog_cli" / "conf" / "task"

# movie_snack on ProcTHOR house_11: remote from the bedroom sofa to the living-room sofa, bread
# from the kitchen counter onto the plate (already on a dining table).
HOUSE_11_PLAN = ["Pick(RemoteControl|4|11, RoboTHORsofaalrid|4|6)", "Place(RemoteControl|4|11, Sofa|7|0)",
                 "Pick(Bread|6|34, CountertopCx|6|0)", "Place(Bread|6|34, Plate|6|26)"]


def load_task(name: str) -> Task:
    import yaml
    return Task.from_mapping(yaml.safe_load((TASKS / f"{name}.yaml").read_text()))


@pytest.fixture(scope="module")
def house_11():
    from epog_cli.scene.procthor import house_to_scene
    f = HOUSES / "house_11.json"
    scene = house_to_scene(json.loads(f.read_text()), "procthor/house_11", str(f))
    return scene, build_navmap(scene)


@pytest.fixture(scope="module")
def generated():
    from epog_cli.scene.generator import generate_task_houses
    task = load_task("movie_snack")
    scene = generate_task_houses(task, 1, 7, "test")[0]
    return scene, build_navmap(scene), task


def scripted_plan(scene, task) -> list[str]:
    """Return a fixed-rule plan: goal children before their parents move (so the plate carries
    the bread), each Pick from its current parent and Place on the first node of the goal parent
    category (the generated house's ids change with the generator, the rule does not)."""
    plan = []
    for g in sorted(task.goals, key=lambda g: g.child in {h.parent for h in task.goals}):
        child = next(n.id for n in scene.by_category(g.child) if n.pickupable)
        parent = scene.by_category(g.parent)[0].id
        plan += [f"Pick({child}, {scene.parent(child)})", f"Place({child}, {parent})"]
    return plan


def execute(w: World, plan, repair: bool = False) -> tuple[list, list]:
    """Run ``plan``; with ``repair``, clear each blocked/unstable/collision obstacle to the
    parking place (the explore_pog rule) and retry. Return (exceptions, errors)."""
    excs, errors, queue = [], [], [parse_action(a) for a in plan]
    for _ in range(100):  # a budget, like the local planner's
        if not queue:
            break
        a = queue.pop(0)
        r = w.step(a)
        if r.error:
            errors.append(r.error)
            break
        if r.exception is None:
            continue
        excs.append(r.exception)
        if not repair:
            break
        ob = r.exception.objects[0]
        if r.exception.type == "inaccessible":  # the injected box shut: open it and retry
            queue = [Action("Open", ob), a] + queue
            continue
        park = w.parking_place(w.room())
        fix = [Action("Pick", ob, w.scene.parent(ob)), Action("Place", ob, park)]
        if w.holding:
            x = w.holding
            fix = [Action("Place", x, park), *fix, Action("Pick", x, park)]
        queue = fix + [a] + queue
    else:
        errors.append("step budget exhausted")
    return excs, errors


def test_plan_reaches_goal_on_procthor_house(house_11):
    scene, nav = house_11
    task = load_task("movie_snack")
    assert not World(scene, nav, start_room=start_room(scene, task)).goal_reached(task)
    with World(scene, nav, start_room=start_room(scene, task)) as w:
        excs, errors = execute(w, HOUSE_11_PLAN)
        assert (excs, errors) == ([], [])
        assert w.goal_reached(task)
        assert w.travel_distance_m > 10 and w.explored_nodes > 40


def in_boxes(plan, obstacles):
    """Return ``plan`` with each Pick of an object an inaccessibility obstacle put in its box
    picking it from the box (as a robot that saw it there plans)."""
    moved = {m: ob.node.id for ob in obstacles for m, _ in ob.moves}
    out = []
    for text in plan:
        a = parse_action(text)
        out.append(str(Action("Pick", a.obj, moved[a.obj])) if a.kind == "Pick" and a.obj in moved else text)
    return out


def test_injected_exceptions_break_and_repairs_fix_procthor_plan(house_11):
    scene, nav = house_11
    task = load_task("movie_snack")
    for seed in range(3):
        obs = plan_obstacles(scene, task, seed, nav=nav)
        assert len(obs) == 2
        # obstacles at nodes the plan acts on (the house holds three pickupable remotes: an
        # obstacle at another one is not met by this plan)
        touched = {x for a in map(parse_action, HOUSE_11_PLAN) for x in (a.obj, a.target)}
        ids = {o.node.id: o.purpose for o in obs if o.parent in touched}
        assert ids
        plan = in_boxes(HOUSE_11_PLAN, obs)
        with World(scene, nav, start_room=start_room(scene, task), obstacles=obs) as w:
            excs, errors = execute(w, plan)
            assert not errors and len(excs) == 1 and not w.goal_reached(task)
            assert excs[0].objects[0] in ids and excs[0].type == ids[excs[0].objects[0]]
        with World(scene, nav, start_room=start_room(scene, task), obstacles=obs) as w:
            excs, errors = execute(w, plan, repair=True)
            assert not errors and w.goal_reached(task)
            assert {e.objects[0] for e in excs} == set(ids)  # both injected exceptions met
            for oid, purpose in ids.items():  # moved out of the way, or (a box) opened where it stands
                if purpose == "inaccessible":
                    assert w.scene.node(oid).open is True
                else:
                    assert w.scene.node(w.scene.parent(oid)).category == "ParkingArea"


def test_plan_on_generated_house(generated):
    scene, nav, task = generated
    plan = scripted_plan(scene, task)
    with World(scene, nav, start_room=start_room(scene, task)) as w:
        assert execute(w, plan) == ([], [])
        assert w.goal_reached(task)
    obs = plan_obstacles(scene, task, 0, nav=nav)
    kinds = {o.node.id: o.purpose for o in obs}
    plan = in_boxes(plan, obs)  # an object injection boxed is picked from its box, as a robot that saw it there plans
    with World(scene, nav, start_room=start_room(scene, task), obstacles=obs) as w:
        excs, errors = execute(w, plan)
        assert not errors and len(excs) == 1 and excs[0].type == kinds[excs[0].objects[0]]
    with World(scene, nav, start_room=start_room(scene, task), obstacles=obs) as w:
        excs, errors = execute(w, plan, repair=True)
        assert not errors and w.goal_reached(task)


def _episode(scene, nav, task, plan, seed):
    obs = plan_obstacles(scene, task, seed, nav=nav)
    with World(scene, nav, start_room=start_room(scene, task), obstacles=obs, seed=seed) as w:
        excs, errors = execute(w, in_boxes(plan, obs), repair=True)
        return (obs, [e.to_dict() for e in excs], errors, w.explored_nodes,
                w.travel_distance_m, w.path, w.explored)


def test_same_seed_same_episode(house_11):
    scene, nav = house_11
    task = load_task("movie_snack")
    a = _episode(scene, nav, task, HOUSE_11_PLAN, 5)
    b = _episode(scene, nav, task, HOUSE_11_PLAN, 5)
    assert a == b
    other = _episode(scene, nav, task, HOUSE_11_PLAN, 0)
    assert [o.node.id for o in a[0]] != [o.node.id for o in other[0]]  # the seed decides what is injected
    for obs, excs in ((a[0], a[1]), (other[0], other[1])):  # what is raised is what was injected
        assert excs and {e["type"] for e in excs} <= {o.purpose for o in obs}
