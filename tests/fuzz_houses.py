"""Seeded fuzzing of the two readers of hostile files (issue 25, point 10): ProcTHOR houses as
``epog scenes import`` reads them, and scene files as ``epog run scene.id=FILE`` loads and plays
them. The bases are real: the shared ProcTHOR houses (``../shared/data/*/``) and the shipped
scene files. Each case is one base with one to three mutations: a key deleted, a value of the
wrong type, a non-finite or huge number, a duplicate id, a parent cycle (scene links), unicode
or a 1 MB / 10 MB string, deep nesting.

Every case must end as one of: ``refused`` (a one-line UserError naming the file, under 1000
characters), ``imported`` / ``loaded`` (and, for the first ``episodes`` of each kind, an oracle
episode that plays to a record); never a traceback, never more than ``HANG_S`` seconds, and the process never
above ``MAX_RSS_MB``. The test (``tests/test_fuzz.py``) runs a few hundred cases in a subprocess;
``make fuzz`` runs thousands::

    python tests/fuzz_houses.py --seed 25 --houses 300 --scenes 40 --episodes 4

prints one JSON summary (counts by outcome and mutation, the failures with their tracebacks, the
peak resident memory) and exits 1 when any case failed.
"""

from __future__ import annotations

import argparse
import copy
import json
import random
import resource
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
HANG_S = 60
MAX_RSS_MB = 500
MAX_MESSAGE = 1000

UNICODE = ["Äpfel|1|2", "\u202eevil", "\ud800", "🍎|1|1", "a\u0000b", "ｆｕｌｌｗｉｄｔｈ", "\n", "", " ", "A" * 81,
           "x/../../etc", "Apple|1|1\"}", "ß" * 100]
NUMBERS: list[Any] = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 10**400, -(10**30), 1e-320,
                      0, -1, 2**63, 1.5]
WRONG: list[Any] = [None, True, "x", 7, 3.25, [], {}, [1, 2], {"x": 1}]


# ------------------------------------------------------------------------------ the tree
def paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    """Return the path (keys/indices) of every node of a JSON tree, the root excluded."""
    out: list[tuple] = []
    todo = [(tree, prefix)]
    while todo:
        node, here = todo.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for k, v in items:
            out.append((*here, k))
            todo.append((v, (*here, k)))
    return out


def get(tree: Any, path: tuple) -> Any:
    for k in path:
        tree = tree[k]
    return tree


def put(tree: Any, path: tuple, value: Any) -> None:
    get(tree, path[:-1])[path[-1]] = value


def leaves(tree: Any, kind: type | tuple) -> list[tuple]:
    return [p for p in paths(tree) if isinstance(get(tree, p), kind) and not isinstance(get(tree, p), bool)]


# ------------------------------------------------------------------------------ mutations
def delete_key(rng: random.Random, t: Any) -> str:
    keyed = [p for p in paths(t) if isinstance(p[-1], str)]
    p = rng.choice(keyed)
    del get(t, p[:-1])[p[-1]]
    return "delete_key"


def wrong_type(rng: random.Random, t: Any) -> str:
    put(t, rng.choice(paths(t)), copy.deepcopy(rng.choice(WRONG)))
    return "wrong_type"


def bad_number(rng: random.Random, t: Any) -> str:
    nums = leaves(t, (int, float))
    if not nums:
        return wrong_type(rng, t)
    put(t, rng.choice(nums), rng.choice(NUMBERS))
    return "bad_number"


def scale_number(rng: random.Random, t: Any) -> str:
    """A plausible-looking change: a number times -1, 0, 10, 100 or 1000 (a unit mix-up)."""
    nums = leaves(t, (int, float))
    if not nums:
        return wrong_type(rng, t)
    p = rng.choice(nums)
    put(t, p, get(t, p) * rng.choice([-1, 0, 10, 100, 1000]))
    return "scale_number"


def duplicate_id(rng: random.Random, t: Any) -> str:
    ids = [p for p in paths(t) if p[-1] == "id" and isinstance(get(t, p), str)]
    if len(ids) < 2:
        return wrong_type(rng, t)
    a, b = rng.sample(ids, 2)
    put(t, b, get(t, a))
    return "duplicate_id"


def unicode_text(rng: random.Random, t: Any) -> str:
    put(t, rng.choice(leaves(t, str)), rng.choice(UNICODE))
    return "unicode"


def long_string(rng: random.Random, t: Any) -> str:
    size = rng.choice([1 << 20, 10 << 20])
    put(t, rng.choice(leaves(t, str)), rng.choice("Az|") * size)
    return f"string_{size >> 20}mb"


def deep_nesting(rng: random.Random, t: Any) -> str:
    """A value wrapped in thousands of lists, or (houses) an object nested hundreds deep."""
    if isinstance(t, dict) and isinstance(t.get("objects"), list) and t["objects"] and rng.random() < 0.5:
        obj = copy.deepcopy(rng.choice(t["objects"]))
        node = obj
        for i in range(rng.choice([60, 400, 900])):
            child = {**{k: v for k, v in obj.items() if k != "children"}, "id": f"Deep|{i}|0"}
            node["children"] = [child]
            node = child
        t["objects"].append(obj)
        return "deep_children"
    put(t, rng.choice(paths(t)), DEEP.format(rng.choice([200, 5000, 100_000])))
    return "deep_lists"


def parent_cycle(rng: random.Random, t: Any) -> str:
    """Scene files: a link back from a node to one of its ancestors (houses: a duplicate id)."""
    links = t.get("links") if isinstance(t, dict) else None
    if not isinstance(links, list) or len(links) < 2:
        return duplicate_id(rng, t)
    parent = {ln.get("target"): ln.get("source") for ln in links if isinstance(ln, dict)}
    if not parent:
        return duplicate_id(rng, t)
    child = rng.choice(list(parent))
    up = child
    for _ in range(rng.randint(1, 4)):
        up = parent.get(up, up)
    links.append({"source": child, "target": up, "relation": "on"})
    return "parent_cycle"


MUTATIONS: list[Callable[[random.Random, Any], str]] = [
    delete_key, wrong_type, bad_number, scale_number, duplicate_id, unicode_text, long_string, deep_nesting,
    parent_cycle]


def mutate(rng: random.Random, base: Any) -> tuple[Any, list[str]]:
    tree = copy.deepcopy(base)
    done = [rng.choice(MUTATIONS)(rng, tree) for _ in range(rng.choice([1, 1, 2, 3]))]
    return tree, done


DEEP = "__epog_fuzz_deep_{}__"


def dumps(tree: Any) -> bytes:
    """JSON text of ``tree`` (NaN/Infinity tokens and huge integers as Python writes them; a
    :data:`DEEP` marker becomes that many nested lists)."""
    import re

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 20_000))  # the deep objects (two levels each) are dumped as they are
    try:
        text = json.dumps(tree)
    finally:
        sys.setrecursionlimit(limit)
    text = re.sub(r'"__epog_fuzz_deep_(\d+)__"', lambda m: "[" * int(m[1]) + "0" + "]" * int(m[1]), text)
    return text.encode("utf-8", "surrogatepass")


# ------------------------------------------------------------------------------ bases
def house_bases() -> list[tuple[str, Any]]:
    files = [*sorted((SHARED / "procthor-houses").glob("house_*.json")),
             *sorted((SHARED / "procthor10k-houses").glob("*.json")),
             *sorted((SHARED / "procthor-generated-houses").glob("*.json"))]
    return [(f.stem, json.loads(f.read_text())) for f in files]


def scene_bases() -> list[tuple[str, Any]]:
    files = sorted((ROOT / "epog_cli" / "scenes" / "paper").glob("*.json"))
    return [(f.stem, json.loads(f.read_text())) for f in files if f.name != "manifest.json"]


# ------------------------------------------------------------------------------ running
class Hang(Exception):
    """A case ran past HANG_S."""


def _alarm(signum, frame):
    raise Hang(f"no end after {HANG_S} s")


def classify(run: Callable[[], str]) -> tuple[str, str]:
    """Return (outcome, detail) of ``run()``: its outcome, ``refused`` with the message, or
    ``failed`` with the traceback (a crash, a hang, a message of several lines or too long)."""
    from epog_cli.errors import UserError

    signal.alarm(HANG_S)
    try:
        return run(), ""
    except UserError as e:
        text = str(e)
        if "\n" in text or len(text) > MAX_MESSAGE:
            return "failed", f"refusal not one short line ({len(text)} characters): {text[:300]!r}"
        return "refused", text
    except BaseException:  # noqa: BLE001 - anything else is what the fuzzing looks for
        return "failed", traceback.format_exc(limit=8)[-3000:]
    finally:
        signal.alarm(0)


def episode_of(scene_file: Path, task: str) -> str:
    from epog_cli.bench.episode import run_episode
    from epog_cli.config import load_config, to_container

    cfg = to_container(load_config("run", [f"scene.id={scene_file}", f"task={task}", "method=oracle"]))
    rec = run_episode(cfg)
    return f"ran:{rec['failure_reason'] or 'success'}"


def house_case(data: bytes, folder: Path, i: int, play: bool) -> str:
    from epog_cli.scene.dataset import import_sources

    src = folder / f"house{i}.json"
    src.write_bytes(data)
    out = folder / f"set{i}"
    report = import_sources([src], out)
    if not play:
        return "imported"
    return "imported+" + episode_of(report.first_paths[0], "breakfast")


def scene_case(data: bytes, folder: Path, i: int, task: str, play: bool) -> str:
    from epog_cli.scene.io import load_scene

    path = folder / f"scene{i}.json"
    path.write_bytes(data)
    load_scene(path)
    return "loaded+" + episode_of(path, task) if play else "loaded"


def peak_mb() -> float:
    """Return this program's peak resident memory (VmHWM; ru_maxrss would count the process it was
    forked from, e.g. pytest, as well)."""
    try:
        with open("/proc/self/status") as f:
            return next(int(ln.split()[1]) for ln in f if ln.startswith("VmHWM")) / 1024
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def fuzz(seed: int, houses: int, scenes: int, episodes: int) -> dict:
    """Run the cases; return the summary (see the module docstring)."""
    from epog_cli.vocabulary import TASKS

    rng = random.Random(seed)
    hb, sb = house_bases(), scene_bases()
    counts: dict[str, int] = {}
    by_mutation: dict[str, dict[str, int]] = {}
    failures: list[dict] = []
    played = {"house": 0, "scene": 0}
    slowest = (0.0, "")
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="epog-fuzz-") as tmp:
        folder = Path(tmp)
        plan = [("house", i) for i in range(houses)] + [("scene", i) for i in range(scenes)]
        for kind, i in plan:
            name, base = rng.choice(hb if kind == "house" else sb)
            tree, muts = mutate(rng, base)
            data = dumps(tree)
            play = played[kind] < episodes and len(data) < (1 << 20)
            if kind == "house":
                run = lambda: house_case(data, folder, i, play)  # noqa: E731
            else:
                task = next((t for t in TASKS if name.startswith(t)), "breakfast")
                run = lambda: scene_case(data, folder, i, task, play)  # noqa: E731
            t0 = time.monotonic()
            outcome, detail = classify(run)
            took = time.monotonic() - t0
            slowest = max(slowest, (took, f"{kind} {i} ({name}: {', '.join(muts)})"))
            played[kind] += "ran:" in outcome
            key = f"{kind}:{outcome.split(':')[0]}"
            counts[key] = counts.get(key, 0) + 1
            if "ran:" in outcome:
                counts[f"{kind}:episodes"] = counts.get(f"{kind}:episodes", 0) + 1
            for m in muts:
                by_mutation.setdefault(m, {}).setdefault(outcome.split("+")[0], 0)
                by_mutation[m][outcome.split("+")[0]] += 1
            if outcome == "failed" or peak_mb() > MAX_RSS_MB:
                failures.append({"case": f"{kind} {i}", "base": name, "mutations": muts, "seconds": round(took, 2),
                                 "peak_rss_mb": round(peak_mb()), "detail": detail})
            for p in folder.iterdir():  # each case starts clean
                if p.is_dir():
                    import shutil

                    shutil.rmtree(p)
                else:
                    p.unlink()
    return {"seed": seed, "cases": len(plan), "counts": dict(sorted(counts.items())),
            "by_mutation": dict(sorted(by_mutation.items())), "failures": failures,
            "peak_rss_mb": round(peak_mb()), "slowest_case_s": round(slowest[0], 2), "slowest_case": slowest[1],
            "wall_s": round(time.monotonic() - t_start, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=25)
    ap.add_argument("--houses", type=int, default=300)
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--episodes", type=int, default=4, help="play an episode on the first N valid cases of each kind")
    args = ap.parse_args(argv)
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 1000))
    summary = fuzz(args.seed, args.houses, args.scenes, args.episodes)
    print(json.dumps(summary, indent=1))
    return 1 if summary["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
