"""Issue 25, point 8: every numeric setting of the schema is checked at composition — finite and
within its declared range — so ``llm.timeout_s=nan``, ``llm.episode_timeout_s=inf``,
``llm.timeout_s=-1`` or ``method.max_steps=-5`` are one line and exit 2, before anything runs.

The fields are found here from the schema's default *values* (not by the checker's type walk),
so a numeric setting added to the schema without a declared range fails
:func:`test_every_numeric_setting_has_a_declared_range`."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epog_cli.config import AblateConf, load_config
from epog_cli.config_ranges import RANGES, check_ranges
from epog_cli.errors import UserError

#: Numeric settings whose default is None (so their default value does not show them).
OPTIONAL_NUMBERS = {"method.max_expansions"}


def numeric_settings(schema=AblateConf, prefix: str = "") -> dict[str, str]:
    """Return {dotted path: "int" | "float" | "list"} of the schema's numeric settings, by default value."""
    out: dict[str, str] = {}
    for f in dataclasses.fields(schema):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        path = prefix + f.name
        if dataclasses.is_dataclass(value):
            out.update(numeric_settings(type(value), path + "."))
        elif isinstance(value, bool):
            continue
        elif isinstance(value, (int, float)):
            out[path] = type(value).__name__
        elif isinstance(value, (list, tuple)) and value and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            out[path] = "list"
    for path in OPTIONAL_NUMBERS:
        out[path] = "int"
    return out


FIELDS = numeric_settings()


def test_every_numeric_setting_has_a_declared_range():
    assert len(FIELDS) >= 39  # seed, workers, method.*, llm.*, executor.*, ablation.seeds, task.scene_count
    assert set(FIELDS) == set(RANGES), "declare a range in epog_cli/config_ranges.py for each numeric setting"


def test_the_defaults_are_within_their_ranges():
    for name in ("run", "ablate"):
        load_config(name, [])  # raises if a default were out of range
    composed = load_config("ablate", ["method=llm", "llm=local", "task=bath"])
    check_ranges(composed, AblateConf)


def override(path: str, kind: str, text: str) -> str:
    return f"{path}=[{text}]" if kind == "list" else f"{path}={text}"


BAD = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "1e400", "-1e400"]),
    st.integers(max_value=-1).map(str),
    st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False).map(repr),
    st.integers(min_value=10**13, max_value=10**40).map(str),
    st.floats(min_value=1e13, allow_nan=False, allow_infinity=False).map(repr),
)


@settings(max_examples=30, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(sorted(FIELDS)), bad=BAD)
def test_nan_inf_negative_and_huge_values_are_refused_naming_the_setting(path, bad):
    """The property, through Hydra's composition: whatever the field and the bad number, one
    line naming the setting (a float given to an int field is refused by the schema's type)."""
    with pytest.raises(UserError) as err:
        load_config("ablate", [override(path, FIELDS[path], bad)])
    message = str(err.value)
    assert "\n" not in message and path.rsplit(".", 1)[-1] in message and len(message) < 400


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -1, -1e-6, 10**18, 1e300])
def test_every_numeric_setting_refuses_each_kind_of_bad_number(bad):
    """Exhaustively, on the composed config as plain data (no Hydra round trip): each field,
    each bad number."""
    import copy

    from epog_cli.config import to_container

    base = to_container(load_config("ablate", []))
    for path, kind in FIELDS.items():
        cfg = copy.deepcopy(base)
        *parents, key = path.split(".")
        node = cfg
        for p in parents:
            node = node[p]
        node[key] = [bad] if kind == "list" else bad
        with pytest.raises(UserError, match=path.replace(".", r"\.")):
            check_ranges(cfg, AblateConf)


@pytest.mark.parametrize("command, setting, needle", [
    ("run", "llm.timeout_s=nan", "llm.timeout_s=nan: must be a finite number"),
    ("run", "llm.episode_timeout_s=inf", "llm.episode_timeout_s=inf: must be a finite number"),
    ("run", "llm.timeout_s=-1", "llm.timeout_s=-1.0: must be in (0, 86400] s"),
    ("run", "method.max_steps=-5", "method.max_steps=-5: must be in [1, 1000000]"),
    ("ablate", "ablation.seeds=[0,-1]", "item -1 must be in [0, 4294967295]"),
    ("ablate", "workers=0", "workers=0: must be in [1, 4096]"),
])
def test_a_bad_number_is_one_line_exit_2_and_nothing_written(command, setting, needle, tmp_path, capsys):
    from epog_cli.cli import main

    out = tmp_path / "out"
    with pytest.raises(SystemExit) as done:
        main([command, "--out", str(out), setting])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert done.value.code == 2 and len(err) == 1 and needle in err[0], err
    assert not out.exists() and not list(tmp_path.iterdir())
