"""How repairs fared in a sweep: per method and exception type, the exceptions raised, those resolved,
and those whose first executed repair failed in the true world (it met an exception the model world
did not show, an action turned out invalid, or the same exception came again) — with the asks,
attempts and model-world rejections the records count (docs/exceptions.md).

Run: ``.venv/bin/python benchmarks/repair_outcomes.py SWEEP_DIR [--format markdown|csv]``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path


def outcomes(records: list[dict]) -> dict[tuple[str, str], Counter]:
    """Return {(method, type): counts} over the records' exceptions."""
    out: dict[tuple[str, str], Counter] = defaultdict(Counter)
    for r in records:
        exc = r.get("exceptions") or []
        raised_by = Counter(e.get("during") for e in exc if e.get("during") is not None)
        for i, e in enumerate(exc):
            c = out[(r["method"], e["type"])]
            c["raised"] += 1
            c["resolved"] += bool(e.get("resolved"))
            c["asks"] += e.get("asks", 0)
            c["attempts"] += e.get("attempts", 0)
            c["failed_attempts"] += e.get("failed_attempts", 0)
            c["model_rejections"] += e.get("model_rejections", 0)
            c["from_a_repair"] += e.get("during") is not None
            c["first_failed_in_world"] += bool(e.get("failed_attempts", 0) or raised_by.get(i))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep")
    ap.add_argument("--format", default="markdown", choices=("markdown", "csv"))
    args = ap.parse_args()
    records = [json.loads(p.read_text()) for p in sorted((Path(args.sweep) / "records").glob("*.json"))]
    rows = sorted(outcomes(records).items())
    keys = ["raised", "resolved", "first_failed_in_world", "from_a_repair", "asks", "attempts", "failed_attempts",
            "model_rejections"]
    if args.format == "csv":
        print("method,type," + ",".join(keys))
        for (m, t), c in rows:
            print(f"{m},{t}," + ",".join(str(c[k]) for k in keys))
        return
    print("| method | type | " + " | ".join(k.replace("_", " ") for k in keys) + " |")
    print("|" + "---|" * (len(keys) + 2))
    for (m, t), c in rows:
        print(f"| {m} | {t} | " + " | ".join(str(c[k]) for k in keys) + " |")
    print(f"\n{len(records)} records. 'first failed in world': the first executed repair did not clear it "
          "(an invalid action, the same exception again, or a new exception it raised).")


if __name__ == "__main__":
    main()
