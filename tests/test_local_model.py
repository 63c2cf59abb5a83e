"""A real model offline: one EPoG episode with SmolLM2-135M-Instruct in-process (`make install-local`).

Slow (the model answers in seconds on this CPU), so deselected by default: `make test-all`.
"""

from __future__ import annotations

import pytest

from epog_cli.bench.episode import run_episode
from epog_cli.config import load_config, to_container
from epog_cli.vocabulary import NOT_RESULTS

pytestmark = pytest.mark.slow


def test_epog_episode_with_the_local_model(tmp_path):
    from epog_cli.llm.local import check_installed

    try:
        check_installed()
    except Exception as e:  # the model is an optional install
        pytest.skip(f"local model not installed: {e}")
    cfg = to_container(load_config("run", [
        "scene.id=paper/bath_00", "task=bath", "method=epog", "llm=local", f"llm.cache={tmp_path / 'c.sqlite'}",
        "method.max_repairs=4"]))
    rec = run_episode(cfg)
    assert rec["llm"].startswith("local")
    assert rec["llm_calls"] >= 2 and rec["tokens_in"] > 0 and rec["tokens_out"] > 0
    assert rec["predictions"], "the belief was estimated by the model"
    # an in-process model has no outage: the episode is a result, its reason a planner's
    assert rec["failure_reason"] is None or rec["failure_reason"] not in NOT_RESULTS
    assert all(p["answer"] is not None or p["failure"] for p in rec["predictions"])  # grounded or classified
