"""Issue 25, point 10: hostile files, fuzzed for good. A seeded run of ``tests/fuzz_houses.py``
(300 mutated real ProcTHOR houses through the importer, 40 mutated shipped scene files through the
scene reader, an oracle episode on the first valid cases of each) in a subprocess of its own, so
its memory is its own: every case is a clean one-line refusal or a valid import/load that plays,
no traceback, no case over 60 s, never above 500 MB. Before: 3 of 320 mutated houses gave
tracebacks on import and 2 of 40 scene files under `epog run` (and, found here, 13 of 180 cases
repeated a 1-10 MB value in their message). ``make fuzz`` runs 3000 + 400 cases."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

FUZZ = Path(__file__).with_name("fuzz_houses.py")


def test_seeded_fuzz_of_houses_and_scene_files_finds_no_crash_hang_or_bloat():
    done = subprocess.run([sys.executable, str(FUZZ), "--seed", "25", "--houses", "300", "--scenes", "40",
                           "--episodes", "4"], capture_output=True, text=True, timeout=1200)
    summary = json.loads(done.stdout)
    failures = "\n\n".join(f"{f['case']} {f['base']} {f['mutations']}:\n{f['detail']}" for f in summary["failures"])
    assert done.returncode == 0 and not summary["failures"], failures
    counts = summary["counts"]
    assert summary["cases"] == 340 == sum(v for k, v in counts.items() if not k.endswith(":episodes"))
    assert counts["house:refused"] > 100 and counts["scene:refused"] > 20  # the mutations do bite
    assert counts.get("house:imported", 0) + counts.get("house:imported+ran", 0) > 20  # and some stay valid
    assert counts.get("house:episodes") == 4 and counts.get("scene:episodes", 0) >= 1
    assert summary["peak_rss_mb"] < 500 and summary["slowest_case_s"] < 60
    print(json.dumps({k: summary[k] for k in ("counts", "peak_rss_mb", "slowest_case_s", "wall_s")}))
