"""A goal parent too small for its goal children together (the synthetic ProcTHOR-10k houses'
bathtub Faucet, 6 x 11 cm, for the SoapBottle and the Cloth): feasibility says ``no_room``, the
oracle fails ``object_not_found`` naming the Faucet before any step, EPoG and Exp. + PoG give the
Faucet up once they have seen the objects' sizes (instead of the two objects taking turns on it until
a budget ends), and with a second, wide Faucet both succeed."""

from __future__ import annotations

import copy
import itertools

import procthor10k_synth as synth
import pytest

from epog_cli.executor.config import ExecutorConfig
from epog_cli.scene.assets import assets_of_type
from epog_cli.scene.catalog import load_task
from epog_cli.scene.feasibility import FIT_SLACK_M, has_room, pair_fits, task_feasibility
from epog_cli.scene.io import save_scene
from epog_cli.scene.model import Box
from epog_cli.scene.procthor import checked_scene

BATH = load_task("bath")
GOAL_OBJECTS = ("SoapBottle", "Cloth")


def _brute_fits(face: Box, a: Box, b: Box, slack: float, n: int = 21) -> bool:
    """Try centre pairs on an n x n grid over the face (edges included), both yaws each."""
    w, d = face.size[0], face.size[1]
    pts = [(w * i / (n - 1), d * j / (n - 1)) for i in range(n) for j in range(n)]
    for (aw, ad), (bw, bd) in itertools.product(((a.size[0], a.size[1]), (a.size[1], a.size[0])),
                                                ((b.size[0], b.size[1]), (b.size[1], b.size[0]))):
        for (ax, ay), (bx, by) in itertools.product(pts, pts):
            ox = (aw + bw) / 2 - abs(ax - bx)
            oy = (ad + bd) / 2 - abs(ay - by)
            if min(ox, oy) <= slack + 1e-12:
                return True
    return False


@pytest.mark.parametrize("face, a, b", [
    ((0.057, 0.115), (0.065, 0.068), (0.208, 0.184)),  # the synthetic bath Faucet, SoapBottle, Cloth
    ((0.188, 0.188), (0.062, 0.062), (0.182, 0.220)),  # a Plate, an Apple, a Bread
    ((0.10, 0.30), (0.05, 0.25), (0.20, 0.05)),        # fits only turned
    ((0.05, 0.05), (0.30, 0.30), (0.30, 0.30)),
    ((0.40, 0.02), (0.30, 0.10), (0.12, 0.10)),
])
@pytest.mark.parametrize("slack", [0.0, FIT_SLACK_M])
def test_pair_fits_agrees_with_a_brute_force(face, a, b, slack):
    box = lambda s: Box((0.0, 0.0, 0.0), (s[0], s[1], 0.1))  # noqa: E731
    assert pair_fits(box(face), box(a), box(b), slack) == _brute_fits(box(face), box(a), box(b), slack)


def test_pair_fits_at_its_boundary():
    """An overlap of exactly ``slack`` still fits; a hair more does not (binary-exact sizes)."""
    box = lambda w: Box((0.0, 0.0, 0.0), (w, w, 0.1))  # noqa: E731
    assert pair_fits(box(1.0), box(1.0), box(1.5), slack=0.25)  # (1 + 1.5) / 2 - 1 == 0.25 on both axes
    assert not pair_fits(box(1.0), box(1.0), box(1.5 + 2 ** -10), slack=0.25)


def test_fit_slack_is_above_the_executors_penetration_tolerance():
    """A pair judged unable to share penetrates more than the executor tolerates at every spot."""
    assert FIT_SLACK_M >= ExecutorConfig().penetration_tol_m


def _wide_faucet_house() -> dict:
    """The 4-room synthetic house with a second, wide bathroom Faucet beside the tiny one."""
    house = synth.four_rooms()
    tiny = next(o for o in house["objects"] if o["id"].startswith("Faucet|"))
    wide = max(assets_of_type("Faucet"), key=lambda a: (a.size_xyz[0] * a.size_xyz[2], a.asset_id))
    extra = copy.deepcopy(tiny)
    extra.update(id=tiny["id"] + "w", assetId=wide.asset_id, children=[])
    extra["position"] = {"x": tiny["position"]["x"], "y": wide.size_xyz[1] / 2, "z": tiny["position"]["z"] + 1.2}
    house["objects"].append(extra)
    return house


@pytest.fixture(scope="module")
def bath_houses(tmp_path_factory):
    """{name: (scene, scene file)} of the tiny-Faucet house and the one with a wide Faucet too."""
    out = {}
    folder = tmp_path_factory.mktemp("bath")
    for name, raw in (("tiny", synth.four_rooms()), ("wide", _wide_faucet_house())):
        scene = checked_scene(raw, f"synth/bath_{name}", name)
        out[name] = (scene, save_scene(scene, folder / f"{name}.json"))
    return out


def test_feasibility_says_the_tiny_faucet_has_no_room(bath_houses):
    scene, _ = bath_houses["tiny"]
    f = task_feasibility(scene, BATH)
    assert (f.feasible, f.missing, f.not_pickupable, f.unreachable, f.no_room) == (False, (), (), (), ("Faucet",))
    assert f.to_dict()["no_room"] == ["Faucet"] and f.unusable() == ("Faucet",)
    (faucet,) = scene.by_category("Faucet")
    assert not has_room(scene, BATH, faucet)
    wide, _ = bath_houses["wide"]
    assert task_feasibility(wide, BATH).feasible
    assert sorted(has_room(wide, BATH, n) for n in wide.by_category("Faucet")) == [False, True]


def _run(path, method):
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container

    return run_episode(to_container(load_config(overrides=[f"scene.id={path}", "task=bath", f"method={method}"])))


def _undoes(actions) -> list[str]:
    """Return the Picks that took a goal object off a Faucet (undoing a goal)."""
    return [a for a in actions if a.startswith(tuple(f"Pick({c}" for c in GOAL_OBJECTS)) and ", Faucet|" in a]


def test_oracle_fails_at_once_naming_the_faucet(bath_houses):
    rec = _run(bath_houses["tiny"][1], "oracle")
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "object_not_found", ["Faucet"])
    assert rec["actions"] == [] and rec["travel_distance_m"] == 0


@pytest.mark.parametrize("method", ["epog", "explore_pog"])
def test_planner_gives_the_full_faucet_up_instead_of_taking_turns(bath_houses, method):
    """The robot sees the sizes of what it observes: once it has seen both goal objects it knows they
    cannot share the Faucet (``scene.feasibility.has_room`` on its belief) and gives it up — EPoG after
    putting at most the first one on it (before it saw the Cloth), Exp. + PoG before putting any."""
    rec = _run(bath_houses["tiny"][1], method)
    assert (rec["success"], rec["failure_reason"], rec["missing_categories"]) == (False, "object_not_found", ["Faucet"])
    acts = rec["actions"]
    onto = [a for a in acts if a.startswith(tuple(f"Place({c}" for c in GOAL_OBJECTS)) and ", Faucet|" in a]
    assert len(onto) <= (1 if method == "epog" else 0) and _undoes(acts) == []  # never taken off again
    assert all(e["resolved"] for e in rec["exceptions"])  # no turn-taking conflict left unanswered


def test_three_tiny_faucets_are_given_up_at_the_first_conflict(tmp_path):
    """The 10-room house has three Bathrooms with the same tiny Faucet: what cannot share the
    first cannot share the others (no bigger), so EPoG tries only one of them."""
    scene = checked_scene(synth.ten_rooms(), "synth/ten", "ten")
    assert len(scene.by_category("Faucet")) == 3 and task_feasibility(scene, BATH).no_room == ("Faucet",)
    rec = _run(save_scene(scene, tmp_path / "ten.json"), "epog")
    assert (rec["failure_reason"], rec["missing_categories"]) == ("object_not_found", ["Faucet"])
    onto = [a for a in rec["actions"] if a.startswith(tuple(f"Place({c}" for c in GOAL_OBJECTS)) and ", Faucet|" in a]
    assert len(onto) == 1 and _undoes(rec["actions"]) == []


@pytest.mark.parametrize("method", ["oracle", "epog"])
def test_with_a_wide_faucet_beside_it_the_task_succeeds(bath_houses, method):
    """The oracle binds the wide Faucet from the start; EPoG may try the tiny one first (it does
    not know the Cloth's size before seeing it), gives it up at the first conflict and moves both
    to the wide one, never taking anything off the wide one again."""
    rec = _run(bath_houses["wide"][1], method)
    assert rec["success"] is True, (rec["failure_reason"], rec["actions"])
    undone = _undoes(rec["actions"])
    if method == "oracle":
        assert undone == [] and not any(a.endswith(", Faucet|5|1)") for a in rec["actions"])
    else:
        assert len(undone) <= 1 and not any(a.endswith(", Faucet|5|1w)") for a in undone)
