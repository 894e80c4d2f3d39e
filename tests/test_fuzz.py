"""Property-based tests: every configuration value and CLI argument either runs or is refused
with a ConfigError / exit code 2 — never a traceback or another exception."""
import math

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps.cli import main  # noqa: E402
from jaxmps.core.validation import ConfigError  # noqa: E402

KEYS = sorted(jaxmps.case_keys("dam_break"))
# values of every kind a user might type: numbers around and beyond ranges, junk, lists
VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-10**6, max_value=10**6),
    st.sampled_from(["", "abc", "nan", "inf", "-inf", "1e400", "0", "-1", "0.02", "bp", "ip1",
                     "true", "no", "0.01,0.02", "1,x", "1e-9"]),
    st.text(max_size=8),
)
# Geometry keys are validated without building huge cases: cap dx from below in this test
SLOW = {"dx"}


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(KEYS + ["colum_width", "dxx", "Model", "a3"]), value=VALUES)
def test_make_case_accepts_or_refuses_cleanly(key, value):
    overrides = {key: value}
    if key != "dx":
        overrides["dx"] = 0.04  # keep accepted cases small
    elif isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value < 0.02:
        return  # a valid but fine resolution: too big for a fuzz loop, covered elsewhere
    try:
        case = jaxmps.make_case("dam_break", **overrides)
    except ConfigError as e:
        msg = str(e)
        assert msg and "\n" not in msg.strip()
        return
    assert case.n_particles > 0
    assert all(math.isfinite(float(v)) for v in case.params.to_dict().values())


class _Accepted(Exception):
    pass


ARG_TOKENS = st.sampled_from([
    "run", "plot", "cases", "dam_break", "hydrostatic", "nosuch", "--dx", "--dt", "--t-end",
    "--model", "--every", "--set", "--out", "--keys", "0.04", "-1", "nan", "x", "bp", "ip9",
    "a0=2", "a0=-1", "dx=0", "tank_width=0.1", "--quiet", "--float32", "/nonexistent/f.h5",
])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(argv=st.lists(ARG_TOKENS, min_size=1, max_size=6))
def test_cli_arguments_run_or_exit_2(argv, tmp_path, capsys, monkeypatch):
    # Only input handling is fuzzed: an accepted run stops at the simulation call (a real run
    # takes seconds per example; runs are covered by the other tests).
    def accepted(*a, **k):
        raise _Accepted

    monkeypatch.setattr(jaxmps, "simulate", accepted)
    monkeypatch.chdir(tmp_path)
    try:
        code = main(argv)
    except _Accepted:
        code = 0
    except SystemExit as e:  # argparse usage errors
        code = e.code
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, code)
    assert "Traceback" not in err


def test_truncated_run_file_is_refused(tmp_path, capsys):
    path = tmp_path / "t.h5"
    assert main(["run", "dam_break", "--dx", "0.04", "--t-end", "0.01", "--every", "5",
                 "--out", str(path), "--quiet"]) == 0
    data = path.read_bytes()
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 3])
    for argv in (["plot", str(cut)], ["run", "dam_break", "--resume", str(cut)]):
        assert main(argv) == 2
    with pytest.raises(jaxmps.io.RunFileError):
        jaxmps.io.load(str(cut))
    assert "Traceback" not in capsys.readouterr().err
