"""Plug-ins by entry point (docs/plugins.md): the example package examples/epog-greedy found
through importlib.metadata like an installed package, run as one episode and in a sweep beside
the built-ins, its identity in records and cell ids; the refusals (broken import, a built-in's
name, another API version, a missing interface); LLM-backend and predictor plug-ins; and a
light ``epog --help`` with a plug-in installed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plugin_env import REPO, install_example, reset_plugins, write_dist  # noqa: E402

from epog_cli.bench.cells import cell_from_config, cell_id  # noqa: E402
from epog_cli.config import load_config, to_container  # noqa: E402
from epog_cli.errors import UserError  # noqa: E402

PLUGIN_MODULES = ("epog_greedy", "broken_plugin", "mismatch_plugin", "shape_plugin", "evil_plugin",
                  "fake_backend", "first_predictor", "looper_plugin")
SCENE = ["scene.id=paper/breakfast_00", "task=breakfast"]


@pytest.fixture
def site(tmp_path, monkeypatch):
    """Return a fresh directory on sys.path that plug-in packages are installed into."""
    target = tmp_path / "site"
    target.mkdir()
    monkeypatch.syspath_prepend(str(target))
    reset_plugins(*PLUGIN_MODULES)
    yield target
    monkeypatch.undo()
    reset_plugins(*PLUGIN_MODULES)


def compose(*overrides: str) -> dict:
    return to_container(load_config("run", list(overrides)))


def error_of(*overrides: str) -> str:
    with pytest.raises(UserError) as e:
        compose(*overrides)
    assert e.value.exit_code == 2
    return str(e.value)


# ---------------------------------------------------------------------------- the example
def test_example_runs_one_episode_and_its_record_names_the_plugin(site, tmp_path):
    from epog_cli.commands.run import run_command

    install_example(site)
    rec = run_command(["method=greedy", *SCENE], json_out=True, out=tmp_path / "runs")
    assert rec["method"] == "greedy" and rec["success"] is True and rec["failure_reason"] is None
    ident = rec["config"]["method"]["plugin"]
    assert (ident["package"], ident["version"], ident["api"]) == ("epog-greedy", "0.1.0", "1.0")
    assert len(ident["source"]) == 12 and rec["versions"]["epog-greedy"] == "0.1.0"
    assert rec["plugins"] == [{"group": "epog.methods", "name": "greedy", **ident}]
    # what it did was measured by the environment: every Place of the plan is in the actions
    assert [a for a in rec["actions"] if a.startswith("Place(Apple")]
    # the oracle's travel is a lower bound on any method's, the greedy planner's included
    oracle = run_command(["method=oracle", *SCENE], json_out=True, out=tmp_path / "runs")
    assert rec["travel_distance_m"] >= oracle["travel_distance_m"] - 1e-6
    assert oracle["plugins"] == [] and "plugin" in oracle["config"]["method"]
    assert oracle["config"]["method"]["plugin"] is None


def test_example_in_a_two_cell_sweep_reported_beside_epog_and_a_changed_plugin_never_resumes(site, tmp_path):
    from epog_cli.commands.ablate import ablate_command, plan_ablation
    from epog_cli.commands.report import render_report

    install_example(site)
    args = ["ablation=offline", "ablation.methods=[epog,greedy]", "ablation.scenes=[paper/breakfast_00]"]
    out = tmp_path / "sweep"
    summary = ablate_command(args, out=out, progress=False, show_table=False)
    assert (summary.total, summary.ran, summary.succeeded) == (2, 2, 2)
    recs = {json.loads(p.read_text())["method"]: json.loads(p.read_text()) for p in (out / "records").glob("*.json")}
    assert set(recs) == {"epog", "greedy"} and recs["greedy"]["plugins"][0]["package"] == "epog-greedy"
    table = render_report(out, "markdown")
    rows = {line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")}
    assert {"EPoG (ours)", "greedy"} <= rows
    assert ablate_command(args, out=out, progress=False, show_table=False).skipped == 2

    old_ids = {c.method: cell_id(c) for c in plan_ablation(args)[1]}
    planner = site / "epog_greedy" / "planner.py"
    planner.write_text(planner.read_text() + "\n# changed\n")
    reset_plugins("epog_greedy")
    new_ids = {c.method: cell_id(c) for c in plan_ablation(args)[1]}
    assert new_ids["epog"] == old_ids["epog"] and new_ids["greedy"] != old_ids["greedy"]
    with pytest.raises(UserError, match="greedy"):
        ablate_command(args, out=out, progress=False, show_table=False)


def test_a_new_plugin_version_is_another_cell_and_a_stale_cell_is_refused(site):
    from epog_cli.bench.episode import run_episode

    builtin_before = cell_id(cell_from_config(compose(*SCENE)))
    install_example(site, version="0.1.0")
    reset_plugins()  # packages are scanned once per process; this one was installed after the scan
    cfg = compose("method=greedy", *SCENE)
    first = cell_id(cell_from_config(cfg))
    assert cell_id(cell_from_config(compose(*SCENE))) == builtin_before  # built-in cells do not move
    reset_plugins("epog_greedy")
    for d in site.glob("epog_greedy-*.dist-info"):
        d.rename(site / "epog_greedy-0.2.0.dist-info")
        (site / "epog_greedy-0.2.0.dist-info" / "METADATA").write_text(
            "Metadata-Version: 2.1\nName: epog-greedy\nVersion: 0.2.0\n")
    assert cell_id(cell_from_config(compose("method=greedy", *SCENE))) != first
    with pytest.raises(UserError, match=r"composed with epog-greedy 0\.1\.0.*epog-greedy 0\.2\.0 .*is installed"):
        run_episode(cfg)


# ---------------------------------------------------------------------------- refusals
def test_a_plugin_that_fails_to_import_is_named(site):
    write_dist(site, "epog-broken", "1.2.0", {"epog.methods": {"broken": "broken_plugin:Method"}},
               {"broken_plugin.py": "import numpyy_not_installed\n"})
    msg = error_of("method=broken", *SCENE)
    assert msg.startswith("method=broken: plug-in package epog-broken 1.2.0")
    assert "failed to import: ModuleNotFoundError: No module named 'numpyy_not_installed'" in msg
    assert "pip uninstall epog-broken" in msg


def test_a_plugin_taking_a_builtin_name_or_another_plugins_name_is_refused(site):
    write_dist(site, "epog-evil", "0.3.0", {"epog.methods": {"epog": "evil_plugin:Method"}},
               {"evil_plugin.py": "class Method:\n    epog_api = '1.0'\n    def run(self, ctx): ...\n"})
    msg = error_of("method=oracle", *SCENE)  # refused whatever method is asked for
    assert "epog-evil 0.3.0" in msg and "takes the name of a built-in method" in msg
    assert "evil_plugin" not in sys.modules  # refused from metadata, never imported
    reset_plugins()
    for d in site.glob("epog_evil-*.dist-info"):
        (d / "entry_points.txt").write_text("[epog.methods]\ntwin = evil_plugin:Method\n")
    write_dist(site, "epog-twin", "1.0.0", {"epog.methods": {"twin": "evil_plugin:Method"}})
    msg = error_of("method=twin", *SCENE)
    assert "two plug-in packages declare method 'twin'" in msg and "epog-evil" in msg and "epog-twin" in msg


@pytest.mark.parametrize("declared, needle", [
    ("'2.0'", "targets epog plug-in API 2.0, which this epog (API 1.1) does not provide"),
    ("'1.7'", "targets epog plug-in API 1.7, which this epog (API 1.1) does not provide"),
    ("None", "does not say which epog plug-in API it targets"),
    ("'one'", "declares epog_api 'one', which is not a version"),
])
def test_an_incompatible_api_version_is_refused_with_a_message(site, declared, needle):
    src = f"class Method:\n    epog_api = {declared}\n    def run(self, ctx): ...\n"
    write_dist(site, "epog-mismatch", "4.0.0", {"epog.methods": {"future": "mismatch_plugin:Method"}},
               {"mismatch_plugin.py": src})
    msg = error_of("method=future", *SCENE)
    assert msg.startswith("method=future: plug-in package epog-mismatch 4.0.0") and needle in msg


@pytest.mark.parametrize("body, needle", [
    ("    epog_api = '1.0'\n", "does not satisfy the method interface: it has no run() method"),
    ("    epog_api = '1.0'\n    config = {'speed': 3}\n    def run(self, ctx): ...\n",
     "its config sets speed, which the group does not have"),
    ("    epog_api = '1.0'\n    needs_true_scene = True\n    def run(self, ctx): ...\n",
     "it declares needs_true_scene, and only the built-in oracle is handed the true scene"),
])
def test_a_plugin_without_the_interface_is_refused(site, body, needle):
    write_dist(site, "epog-shape", "0.0.1", {"epog.methods": {"shape": "shape_plugin:Method"}},
               {"shape_plugin.py": "class Method:\n" + body})
    msg = error_of("method=shape", *SCENE)
    assert "epog-shape 0.0.1" in msg and needle in msg and "docs/plugins.md" in msg


def test_api_versions_are_compatible_within_a_major_version():
    from epog_cli.api import API_VERSION
    from epog_cli.plugins import api_compatible, parse_api_version

    assert parse_api_version(API_VERSION) == (1, 1) and parse_api_version("1") == (1, 0)
    assert parse_api_version("1.0.0") is None and parse_api_version(1.0) is None
    cases = {((1, 0), (1, 0)): True, ((1, 0), (1, 1)): True, ((1, 2), (1, 1)): False, ((1, 0), (1, 4)): True, ((1, 5), (1, 4)): False,
             ((0, 9), (1, 0)): False, ((2, 0), (1, 9)): False}
    assert {k: api_compatible(*k) for k in cases} == cases


# ---------------------------------------------------------------------------- other groups
FAKE_BACKEND = '''
import json, re
from epog_cli.api import RawResponse

class Backend:
    """Answers a choice prompt with the first id listed in it (a test double)."""
    epog_api = "1.0"
    generative, cache_only = True, False

    def __init__(self, settings):
        self.settings, self.provider, self.model = settings, "fake", "first-listed"

    def check(self):
        return None

    def call(self, request):
        text = request.messages[-1]["content"]
        ids = re.findall(r"^\\W*(\\S+\\|\\S*): ", text, flags=re.M)
        key = "room" if "Which room" in text else "receptacle"
        return RawResponse(json.dumps({key: ids[0]}) if ids else "[]", tokens_in=10, tokens_out=5)
'''

FIRST_PREDICTOR = '''
from epog_cli.api import Prediction

class First:
    """Predicts the first offered option that is not excluded (a test double)."""
    epog_api = "1.0"

    def __init__(self, llm, usage):
        self.usage = usage

    def _first(self, options, excluded):
        left = [o for o in options if o.id not in excluded]
        return Prediction(left[0].id, "first offered", None) if left else Prediction(None, "", "no_options")

    def predict_room(self, category, rooms, excluded):
        return self._first(rooms, excluded)

    def predict_receptacle(self, category, room, receptacles, excluded):
        return self._first(receptacles, excluded)
'''


def test_llm_backend_and_predictor_plugins_run_and_are_recorded(site):
    from epog_cli.bench.episode import run_episode

    write_dist(site, "epog-fake-llm", "0.5.0", {"epog.llm_backends": {"fake": "fake_backend:Backend"},
                                               "epog.predictors": {"first": "first_predictor:First"}},
               {"fake_backend.py": FAKE_BACKEND, "first_predictor.py": FIRST_PREDICTOR})
    quiet = ["executor.inject_exceptions=false", "llm.cache=null"]
    cfg = compose("llm=fake", *SCENE, *quiet)
    from epog_cli.llm.describe import describe_model
    from epog_cli.llm.settings import settings_from

    assert describe_model(settings_from(cfg["llm"])) == (
        "fake: fake/first-listed served by plug-in package epog-fake-llm 0.5.0 "
        "(epog.llm_backends: fake = fake_backend:Backend)")
    rec = run_episode(cfg)
    assert rec["llm"] == "fake" and rec["llm_calls"] > 0 and rec["tokens_in"] == 10 * rec["llm_calls"]
    assert rec["config"]["llm"]["plugin"]["package"] == "epog-fake-llm"
    assert [p["group"] for p in rec["plugins"]] == ["epog.llm_backends"]
    rec = run_episode(compose("llm.predictor=first", *SCENE, *quiet))
    assert rec["llm_calls"] == 0 and rec["predictions"]
    assert {p["raw"] for p in rec["predictions"] if "raw" in p} <= {"first offered"}
    assert rec["config"]["llm"]["predictor_plugin"]["version"] == "0.5.0"
    assert "llm.predictor=nope: unknown predictor" in error_of("llm.predictor=nope", *SCENE)
    assert "needs a generative model" in error_of("llm.predictor=llm", *SCENE)  # refused before any cell runs


# ---------------------------------------------------------------------------- --help
def test_help_stays_light_with_the_plugin_installed(tmp_path):
    site = install_example(tmp_path / "site")
    code = ("import sys; from epog_cli.cli import app\n"
            "try:\n    app(['--help'], prog_name='epog')\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('pybullet', 'litellm', 'pandas', 'hydra', 'networkx', 'epog_greedy', "
            "'epog_cli.plugins', 'importlib.metadata') if m in sys.modules))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO)])}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "run" in p.stdout and p.stdout.strip().splitlines()[-1] == "[]"


LOOPER = '''
from epog_cli.api import Action, Result

class Looper:
    """Walks between two rooms for ever (a test double): the environment must stop it."""
    epog_api = "1.0"

    def run(self, ctx):
        rooms = [r.id for r in ctx.knowledge.rooms()][:2]
        i = 0
        while True:
            ctx.env.step(Action("Walk", rooms[i % 2]))
            i += 1
'''


def test_the_environment_enforces_the_step_budget_on_a_plugin(site):
    from epog_cli.bench.episode import run_episode

    write_dist(site, "epog-looper", "0.0.1", {"epog.methods": {"looper": "looper_plugin:Looper"}},
               {"looper_plugin.py": LOOPER})
    rec = run_episode(compose("method=looper", "method.max_steps=7", *SCENE))
    assert rec["success"] is False and rec["failure_reason"] == "step_limit"
    assert len(rec["actions"]) == 7 and all(a.startswith("Walk(") for a in rec["actions"])
    assert rec["travel_distance_m"] > 0
    from epog_cli.plugins import TrackedEnvironment

    # the environment a plug-in drives offers the Environment protocol, not the referee's goal
    # check nor the world's true scene
    assert not hasattr(TrackedEnvironment, "goal_reached") and not hasattr(TrackedEnvironment, "scene")
    assert not hasattr(TrackedEnvironment, "__getattr__")
