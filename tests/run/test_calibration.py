"""Calibration: reference traces, bounded variables, the trace loss, twin experiments that
recover known coefficients, the `jaxmps calibrate` command, and vmapped/sharded ensembles."""
import json
import math
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import calibration as cal
from jaxmps import cli, data
from jaxmps.analysis.signals import window_mean
from jaxmps.run.ensemble import ensemble, grid

REF = os.path.dirname(data.path("koshizuka_oka_1996_surge_mps"))  # the bundled reference data
SMALL_TANK = dict(dx=0.04, tank_width=0.3, depth=0.3, tank_height=0.4)
N_STEPS = 40


@pytest.fixture(scope="module")
def twin():
    """IP1 tank start-up at the default coefficients: the 'measured' trace of a twin experiment."""
    case = jaxmps.make_case("hydrostatic", model="ip1", **SMALL_TANK)
    tr = jax.jit(lambda p: jaxmps.rollout(case, p, N_STEPS))(case.params)
    assert int(tr["status"][-1]) == 0
    return case, cal.Trace(np.asarray(tr["time"]), np.asarray(tr["bottom_pressure"]), "twin")


def test_lobovsky_reference_is_made_dimensional():
    path = os.path.join(REF, "lobovsky_2014_h300_p1.csv")
    tr = cal.load_reference(path, H=0.3)
    raw = np.array([[float(x) for x in ln.split(",")] for ln in open(path)
                    if ln[0].isdigit() or ln[0] == "-"])
    assert np.all(np.diff(tr.time) > 0)
    # t = t* / sqrt(g/H), p = p* rho g H
    assert tr.time[0] == pytest.approx(raw[:, 0].min() / math.sqrt(9.81 / 0.3))
    t_unique, n = np.unique(raw[:, 0], return_counts=True)
    single = raw[np.isin(raw[:, 0], t_unique[n == 1])]
    k = np.argmax(single[:, 1])  # a sample whose time is not repeated (repeats are averaged)
    t_k = single[k, 0] / math.sqrt(9.81 / 0.3)
    assert np.interp(t_k, tr.time, tr.value) == pytest.approx(single[k, 1] * 1000 * 9.81 * 0.3)
    with pytest.raises(cal.CalibrationError, match="column height H"):
        cal.load_reference(path)
    with pytest.raises(cal.CalibrationError, match="does not exist"):
        cal.load_reference("nowhere.csv", H=0.3)


def test_bounds_round_trip_and_reject_outside_start():
    b = cal.make_bounds(["a0", "c"])
    for name, v in [("a0", 0.096), ("c", 1.001)]:
        assert float(b[name].forward(b[name].inverse(v))) == pytest.approx(v, rel=1e-12)
    with pytest.raises(jaxmps.ConfigError, match="not inside the bounds"):
        b["c"].inverse(0.9)
    with pytest.raises(jaxmps.ConfigError, match="cannot fit 'a3'"):
        cal.make_bounds(["a3"])


def test_trace_loss_is_zero_on_itself_and_positive_otherwise(twin):
    case, ref = twin
    f = cal.TraceLoss("bottom_pressure", ref, window=0.005).bind(ref.time, case.dt)
    assert float(f({"bottom_pressure": jnp.asarray(ref.value)})) == 0.0
    assert float(f({"bottom_pressure": jnp.asarray(1.1 * ref.value)})) > 1e-4
    # a moving average keeps a constant
    np.testing.assert_allclose(np.asarray(window_mean(jnp.ones(9), 4)), 1.0)
    far = cal.TraceLoss("bottom_pressure", ref, shift=10.0)
    with pytest.raises(cal.CalibrationError, match="fewer than 2 samples"):
        far.bind(ref.time, case.dt)


def test_twin_experiment_recovers_ip1_a0_a1(twin):
    """Start 100 % / 40 % away from the truth (a0 = 0.096, a1 = 0.96); L-BFGS through the
    rollout's adjoint gradient recovers both within 2 % (in practice to ~1e-6)."""
    case, ref = twin
    res = cal.calibrate(case, cal.TraceLoss("bottom_pressure", ref), ("a0", "a1"), N_STEPS,
                        estimator=cal.Exact(), start={"a0": 0.2, "a1": 0.6}, iterations=25,
                        tol=1e-8, progress=False)
    assert res.loss_best < 1e-3 * res.loss_initial
    assert res.best["a0"] == pytest.approx(0.096, rel=0.02)
    assert res.best["a1"] == pytest.approx(0.96, rel=0.02)
    assert res.history[0]["a0"] == pytest.approx(0.2)


def test_calibrate_command(twin, tmp_path, capsys):
    case, ref = twin
    csv = tmp_path / "ref.csv"
    np.savetxt(csv, np.c_[ref.time, ref.value], delimiter=",", header="t,p", comments="")
    common = ["calibrate", "hydrostatic", "--model", "ip1", "--dx", "0.04",
              "--set", "tank_width=0.3", "--set", "depth=0.3", "--set", "tank_height=0.4",
              "--reference", str(csv), "--quiet"]
    assert cli.main(common + ["--fit", "a9"]) == 2
    assert "cannot fit 'a9'" in capsys.readouterr().err
    assert cli.main(common + ["--fit", "a0", "--start", "a1=0.5"]) == 2
    # refused before anything compiles: nothing to fit, bounds for another name, no overlap
    assert cli.main(common + ["--fit", ","]) == 2
    assert cli.main(common + ["--fit", "a0", "--bounds", "a1=0:1"]) == 2
    assert cli.main(common + ["--fit", "a0", "--t-min", "50"]) == 2
    assert "fewer than 2 samples" in capsys.readouterr().err
    out = tmp_path / "rep"
    # same structure as the twin experiment: reuses its compiled iteration
    assert cli.main(common + ["--fit", "a0,a1", "--start", "a0=0.15,a1=0.8", "--iterations", "3",
                              "--estimator", "exact",
                              "--t-end", str(N_STEPS * case.dt), "--out", str(out)]) == 0
    rep = json.loads((out / "calibration.json").read_text())
    assert rep["fit"] == ["a0", "a1"] and rep["iterations"] == 3
    assert rep["loss_best"] < rep["loss_initial"]
    assert (out / "trace.png").stat().st_size > 0 and (out / "loss.png").stat().st_size > 0
    assert rep["settings"]["estimator"] == "exact" and rep["settings"]["optimizer"] == "lbfgs"
    # the slice through the fit: the best value and +-10 %, +-20 % of it; its middle is the
    # best iterate's loss
    sl = rep["slices"]["a0"]
    assert len(sl["values"]) == 5 and sl["values"][2] == pytest.approx(rep["best"]["a0"])
    assert sl["loss"][2] == pytest.approx(rep["loss_best"], rel=1e-9)


@pytest.fixture(scope="module")
def grid_run(twin):
    """A 2 x 3 grid over (a0, a1) of the twin's tank, 10 steps, on one device."""
    case, _ = twin
    batch, coords = grid(case.params, a0=[0.05, 0.1], a1=[0.5, 1.0, 1.5])
    return batch, coords, ensemble(case, batch, 10)


def test_ensemble_equals_separate_rollouts(twin, grid_run):
    case, _ = twin
    batch, coords, out = grid_run
    assert coords["a0"].tolist() == [0.05] * 3 + [0.1] * 3
    assert out["bottom_pressure"].shape == (6, 10)
    for k in (0, 4):
        p = case.params.replace(a0=coords["a0"][k], a1=coords["a1"][k])
        one = jaxmps.rollout(case, p, 10)
        np.testing.assert_allclose(np.asarray(out["bottom_pressure"][k]),
                                   np.asarray(one["bottom_pressure"]), rtol=1e-10, atol=1e-9)


def test_ensemble_grows_capacities_on_overflow(twin):
    """Capacities are static inside the compiled ensemble: a member that overflows the neighbour
    table stops with the bit, and ensemble() grows the table and runs the batch again."""
    import dataclasses

    from jaxmps.cases.registry import build_neighbors, grown
    from jaxmps.core.state import Status

    case, _ = twin
    # rebuilt every step, a table of 24 for the tank's 28 neighbours: one growth, to 40
    cfg24 = case.cfg.replace(skin=0.0, max_neighbors=24)
    nbr24, _ = build_neighbors(case.state.position, case.state.active, cfg24)
    small = dataclasses.replace(case, cfg=cfg24, state=case.state.replace(nbr=nbr24))
    batch, _ = grid(case.params, a0=[0.05, 0.1])
    out = ensemble(small, batch, 6, chunk=6)
    need = int(np.max(np.asarray(out["max_neighbors"])))
    # the reference starts with the table the growth ends at, so the regrown ensemble and the
    # reference share one compilation
    cfg_ref = cfg24
    while cfg_ref.max_neighbors < need:
        cfg_ref = grown(cfg_ref, Status.NEIGHBOR_OVERFLOW)
    nbr, _ = build_neighbors(case.state.position, case.state.active, cfg_ref)
    full = dataclasses.replace(case, cfg=cfg_ref, state=case.state.replace(nbr=nbr))
    ref = ensemble(full, batch, 6, chunk=6)
    assert np.all(np.asarray(out["status"]) == 0) and np.all(np.asarray(ref["status"]) == 0)
    np.testing.assert_allclose(np.asarray(out["bottom_pressure"]),
                               np.asarray(ref["bottom_pressure"]), rtol=1e-9, atol=1e-9)
    assert need > 24 and cfg_ref.max_neighbors == 40  # the overflow was real; one growth


SHARDED = """
import sys, jax, numpy as np
jax.config.update("jax_enable_x64", True)
import jaxmps
from jaxmps.run.ensemble import ensemble, grid
assert len(jax.devices()) == 4, jax.devices()
case = jaxmps.make_case("hydrostatic", model="ip1", dx=0.04, tank_width=0.3, depth=0.3,
                        tank_height=0.4)
batch, _ = grid(case.params, a0=[0.05, 0.1], a1=[0.5, 1.0, 1.5])  # 6 members on 4 devices: padded
many = ensemble(case, batch, 10)
assert len(many["bottom_pressure"].sharding.device_set) == 4
np.save(sys.argv[1], np.asarray(many["bottom_pressure"]))
print("ok", many["bottom_pressure"].shape)
"""


def test_ensemble_sharded_over_four_host_devices_equals_one_device(grid_run, tmp_path):
    """The same grid sharded over four (forced) host devices in a subprocess equals the
    one-device ensemble of this process."""
    out_path = tmp_path / "sharded.npy"
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
    r = subprocess.run([sys.executable, "-c", SHARDED, str(out_path)], env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ok (6, 10)" in r.stdout
    np.testing.assert_allclose(np.load(out_path), np.asarray(grid_run[2]["bottom_pressure"]),
                               rtol=1e-12, atol=1e-9)
