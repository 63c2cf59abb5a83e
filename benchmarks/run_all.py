"""Run every benchmark script in this folder (``make bench``), one after another, printing their tables."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def main() -> int:
    """Run each ``bench_*.py`` beside this file; return the number of scripts that failed."""
    here = Path(__file__).resolve().parent
    failed = 0
    for script in sorted(here.glob("bench_*.py")):
        print(f"\n=== {script.name} ===", flush=True)
        rc = subprocess.call([sys.executable, str(script)], cwd=here.parent)
        if rc != 0:
            print(f"{script.name} exited with {rc}", flush=True)
            failed += 1
    return failed


if __name__ == "__main__":
    sys.exit(main())
