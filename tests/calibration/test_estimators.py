"""Gradient estimators of the calibration: the windowed (multiple-shooting) gradient equals the sum
of each window's exact gradient from its own start state; the realisation ensemble's loss and
gradient are the means of separate runs; trace features against their definitions; the default
estimator's fit on a tank and the new CLI options' errors.

Small hydrostatic tank (dx 0.04) at IP1 in float64, 48 steps."""
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import calibration as cal
from jaxmps import cli
from jaxmps.solver.scan import make_chunk

TANK = dict(dx=0.04, tank_width=0.3, depth=0.3, tank_height=0.4)
N, W = 48, 16
FIT = ("a0", "a1")
TRUTH = {"a0": 0.096, "a1": 0.96}


@pytest.fixture(scope="module")
def tank():
    case = jaxmps.make_case("hydrostatic", model="ip1", **TANK)
    tr = jax.jit(lambda p: jaxmps.rollout(case, p, N))(case.params)
    assert int(tr["status"][-1]) == 0
    ref = cal.Trace(np.asarray(tr["time"]), 1.03 * np.asarray(tr["bottom_pressure"]), "ref")
    return case, ref


def _grad(case, loss, estimator, n=N, values=None):
    obj = cal.Objective(case, loss, FIT, n, estimator=estimator)
    return obj(values or {"a0": 0.12, "a1": 0.8})


def test_windowed_gradient_is_the_sum_of_the_windows_exact_gradients(tank):
    """With a point-wise loss and no smoothing, the loss is a sum over samples; cutting the
    gradient every W steps must give exactly the sum over windows of the exact gradient of each
    window's part of the loss, from the state the full run reaches at the window's start."""
    case, ref = tank
    values = {"a0": 0.12, "a1": 0.8}
    loss = cal.TraceLoss("bottom_pressure", ref)
    val_w, g_w, _ = _grad(case, loss, cal.Windowed(W, cal.Realisations(1)), values=values)
    val_x, g_x, _ = _grad(case, loss, cal.Exact(), values=values)
    assert val_w == pytest.approx(val_x, rel=1e-12)  # the cut changes gradients only

    prm = case.params.replace(**values)
    chunk = make_chunk(case.cfg, case.probes, W)
    state, total = case.state, {k: 0.0 for k in FIT}
    times = float(case.state.time) + case.dt * np.arange(1, N + 1)
    n_total = int(np.sum(loss.grid(times)[1]))  # samples that count in the full loss
    for j in range(N // W):
        seg = times[j * W:(j + 1) * W]
        # this window's samples, weighted as in the full loss (sum of weights = W / n_total)
        part = cal.TraceLoss("bottom_pressure", ref, t_min=seg[0] - 1e-9, t_max=seg[-1] + 1e-9)
        st, data = part.arrays(seg, case.dt)
        start = state

        def f(v, start=start, st=st, data=data):
            tr = jaxmps.rollout(case, prm.replace(**v), W, state=start)
            return cal.value(tr["bottom_pressure"], st, data) * len(seg) / n_total

        g = jax.grad(f)({k: jnp.asarray(v) for k, v in values.items()})
        for k in FIT:
            total[k] += float(g[k])
        state, _ = chunk(state, prm, W)
    for k in FIT:
        assert g_w[k] == pytest.approx(total[k], rel=1e-7), k
    # and the cut matters: over 48 steps the windowed gradient differs from the exact one
    assert any(abs(g_w[k] - g_x[k]) > 1e-6 * abs(g_x[k]) for k in FIT)


def test_realisation_ensemble_is_the_mean_of_separate_runs(tank):
    case, ref = tank
    loss = cal.TraceLoss("bottom_pressure", ref, window=0.004)
    reals = cal.Realisations(3, spread=0.04)
    val, g, members = _grad(case, loss, cal.Exact(reals))
    steps = reals.steps(case.dt)
    assert steps == pytest.approx(case.dt * np.array([0.98, 1.0, 1.02]))
    sep = [_grad(dataclasses.replace(case, params=case.params.replace(dt=float(dt))), loss, cal.Exact())
           for dt in steps]
    np.testing.assert_allclose(members, [s[0] for s in sep], rtol=1e-10)
    assert val == pytest.approx(np.mean(members), rel=1e-12)
    for k in FIT:
        assert g[k] == pytest.approx(np.mean([s[1][k] for s in sep]), rel=1e-8)
    assert np.ptp(members) > 0  # each realisation is its own run


def test_perturbed_realisations_start_apart_and_keep_walls():
    case = jaxmps.make_case("hydrostatic", model="ip1", **TANK)
    states = cal.Realisations(2, perturb=0.01, seed=3).states(case.state, case.cfg.l0)
    d = np.asarray(states.position[1] - states.position[0])
    fluid = np.asarray((case.state.kind == jaxmps.Kind.FLUID) & case.state.active)
    assert np.all(d[~fluid] == 0.0)
    rms = np.sqrt(np.mean(np.sum(np.asarray(states.position[0] - case.state.position)[fluid] ** 2, -1)))
    assert rms == pytest.approx(0.01 * case.cfg.l0, rel=0.1)
    assert cal.Realisations(2).states(case.state, case.cfg.l0) is None


@pytest.mark.parametrize("bad, match", [
    (dict(n=0), "need a whole number"), (dict(perturb=0.2), "fraction of dx"),
    (dict(spread=0.5), "spread"),
])
def test_realisations_reject_bad_settings(bad, match):
    with pytest.raises(jaxmps.ConfigError, match=match):
        cal.Realisations(**bad)


def test_features_match_their_definitions_and_have_gradients():
    dt = 1e-3
    t = dt * np.arange(1, 601)
    p = np.where(t < 0.2, 0.0, 1000.0 * np.exp(-(t - 0.25) ** 2 / 0.001)) + 300.0 * (t > 0.2)
    ref = cal.Trace(t, p)
    got = {}
    for feat in cal.Feature:
        ls = cal.TraceLoss("p", ref, feature=feat, scale=1000.0, t_min=0.1, t_max=0.55,
                           threshold=500.0)
        st, d = ls.arrays(t, dt)
        if feat not in (cal.Feature.TRACE, cal.Feature.ROUGHNESS):
            got[feat] = float(cal.feature_of(jnp.asarray(p), feat, d))
        assert float(cal.value(jnp.asarray(p), st, d)) == pytest.approx(0.0, abs=1e-20)
        # gradient with respect to a uniform offset of the model trace against central differences
        f = lambda s: cal.value(jnp.asarray(p) + s, st, d)  # noqa: E731
        h = 0.5
        fd = (float(f(40.0 + h)) - float(f(40.0 - h))) / (2 * h)
        assert float(jax.grad(f)(40.0)) == pytest.approx(fd, rel=1e-3, abs=1e-12), feat
    sel = (t >= 0.1) & (t <= 0.55)
    assert got[cal.Feature.PLATEAU] == pytest.approx(p[sel].mean(), rel=1e-12)
    assert got[cal.Feature.IMPULSE] == pytest.approx(p[sel].sum() * dt, rel=1e-12)
    # the soft maximum is within tau log T of the maximum (tau = 10 Pa here)
    assert p.max() - 10.0 * np.log(sel.sum()) <= got[cal.Feature.PEAK] <= p.max()
    crossing = t[np.argmax(p >= 500.0)]
    assert got[cal.Feature.ARRIVAL] == pytest.approx(crossing, abs=3 * dt)
    # roughness: a 50 Hz oscillation of amplitude A on a plateau, about a 0.02 s (one-period)
    # moving average, has rms A / sqrt(2); its loss and gradient in the amplitude
    osc = 300.0 + 40.0 * np.sin(2 * np.pi * 50.0 * t)
    ls = cal.TraceLoss("p", cal.Trace(t, osc), feature=cal.Feature.ROUGHNESS, window=0.02,
                       scale=1000.0, t_min=0.1, t_max=0.5)
    st, d = ls.arrays(t, dt)
    assert float(cal.roughness_of(jnp.asarray(osc), st[1], d)) == pytest.approx(40.0 / np.sqrt(2), rel=3e-3)
    f = lambda a: cal.value(300.0 + a * jnp.sin(2 * jnp.pi * 50.0 * jnp.asarray(t)), st, d)  # noqa: E731
    assert float(f(40.0)) == pytest.approx(0.0, abs=1e-12) and float(f(60.0)) > 1e-5
    fd = (float(f(50.0 + 0.01)) - float(f(50.0 - 0.01))) / 0.02
    assert float(jax.grad(f)(50.0)) == pytest.approx(fd, rel=1e-5)


def test_default_estimator_recovers_a0_on_a_tank_twin(tank):
    """The default estimator (central differences over 4 realisations, Adam) on a twin of the
    tank start-up whose reference is none of the model's realisations: a0 from 50 % off to
    within 10 % of the truth."""
    case, _ = tank
    tr = jax.jit(lambda p: jaxmps.rollout(case, p, N))(case.params.replace(dt=case.dt * 1.005))
    ref = cal.Trace(np.asarray(tr["time"]), np.asarray(tr["bottom_pressure"]), "twin")
    res = cal.calibrate(case, cal.TraceLoss("bottom_pressure", ref), ("a0",), N,
                        start={"a0": 0.144}, iterations=25, progress=False)
    assert res.settings["estimator"] == "differences" and res.settings["realisations"]["n"] == 4
    assert res.best["a0"] == pytest.approx(0.096, rel=0.1)
    assert res.loss_best < 0.1 * res.loss_initial


def test_windowed_estimator_fits_the_tank_and_reports_its_settings(tank, tmp_path):
    """The windowed estimator over 2 realisations on a twin of the tank start-up: Adam moves a0
    from 50 % off toward the truth and the loss falls; the report holds every realisation."""
    case, _ = tank
    tr = jax.jit(lambda p: jaxmps.rollout(case, p, N))(case.params)
    ref = cal.Trace(np.asarray(tr["time"]), np.asarray(tr["bottom_pressure"]), "twin")
    est = cal.Windowed(W, cal.Realisations(2))
    res = cal.calibrate(case, cal.TraceLoss("bottom_pressure", ref), ("a0",), N, estimator=est,
                        start={"a0": 0.144}, iterations=12, progress=False)
    assert res.loss_best < 0.2 * res.loss_initial
    assert abs(res.best["a0"] - 0.096) < 0.5 * abs(0.144 - 0.096)
    assert res.settings["estimator"] == "windowed" and res.settings["window_steps"] == W
    assert res.members["initial"]["bottom_pressure"].shape == (2, N)
    assert len(res.history[0]["losses"]) == 2
    res.slices = cal.loss_slices(case, cal.TraceLoss("bottom_pressure", ref), res, N, estimator=est,
                                 rel=(-0.2, 0.2))
    assert len(res.slices["a0"]["loss"]) == 3
    paths = cal.report(res, str(tmp_path / "rep"))
    rep = json.loads(open(paths[0]).read())
    assert rep["settings"]["realisations"]["n"] == 2
    assert np.shape(rep["realisation_traces"]["best"]["bottom_pressure"]) == (2, N)


def test_calibrate_cli_rejects_bad_estimator_options(tank, tmp_path, capsys):
    case, ref = tank
    csv = tmp_path / "ref.csv"
    np.savetxt(csv, np.c_[ref.time, ref.value], delimiter=",", header="t,p", comments="")
    common = ["calibrate", "hydrostatic", "--model", "ip1", "--dx", "0.04", "--fit", "a0",
              "--set", "tank_width=0.3", "--set", "depth=0.3", "--set", "tank_height=0.4",
              "--reference", str(csv), "--quiet", "--out", str(tmp_path / "never")]
    for extra, match in [(["--estimator", "windowed", "--window-steps", "0"], "window_steps=0"),
                         (["--realisations", "0"], "0 realisations"),
                         (["--perturb", "0.5"], "perturb 0.5"),
                         (["--estimator", "exact", "--window-steps", "10"], "--window-steps"),
                         (["--step", "0"], "step=0"),
                         (["--estimator", "windowed", "--step", "0.1"], "--step is an option"),
                         (["--optimizer", "lbfgs"], "--optimizer lbfgs needs"),
                         (["--feature", "peak,peek"], "'peek' is not one of")]:
        assert cli.main(common + extra) == 2, extra
        assert match in capsys.readouterr().err


def test_objective_refuses_a_failed_rollout_instead_of_a_silent_zero_gradient(tank):
    """Steps after a failure are skipped, so the trace freezes and the gradient would read 0:
    the objective raises, naming the cause."""
    case, ref = tank
    strict = jaxmps.make_case("hydrostatic", model="ip1", cg_maxiter=1, **TANK)
    obj = cal.Objective(strict, cal.TraceLoss("bottom_pressure", ref), FIT, 8, estimator=cal.Exact())
    with pytest.raises(cal.RolloutFailed, match="1 of 1 realisation"):
        obj({"a0": 0.1, "a1": 0.9})
    with pytest.raises(cal.RolloutFailed, match="Poisson solve did not converge"):
        obj.value({"a0": 0.1, "a1": 0.9})


def test_difference_estimator_is_the_central_difference_of_the_mean_loss(tank):
    """Differences(h) on the logits: (L(z + h) - L(z - h)) / 2h of the ensemble-mean loss, each
    realisation at every point (one batch), converted to dL/dv by the sigmoid's derivative."""
    case, ref = tank
    loss = cal.TraceLoss("bottom_pressure", ref)
    reals = cal.Realisations(2)
    est = cal.Differences(0.05, reals)
    values = {"a0": 0.12, "a1": 0.8}
    val, g, members = cal.Objective(case, loss, FIT, N, estimator=est)(values)
    fwd = cal.Objective(case, loss, FIT, N, estimator=cal.Exact(reals))
    assert val == pytest.approx(fwd.value(values), rel=1e-12)
    b = cal.make_bounds(FIT)
    for k in FIT:
        z = b[k].inverse(values[k])
        lp = fwd.value({**values, k: float(b[k].forward(z + 0.05))})
        lm = fwd.value({**values, k: float(b[k].forward(z - 0.05))})
        assert g[k] == pytest.approx((lp - lm) / 0.1 / float(b[k].derivative(z)), rel=1e-9), k
    # on this smooth start-up the differences agree with the exact gradient to O(h^2)
    _, g_exact, _ = fwd(values)
    for k in FIT:
        assert g[k] == pytest.approx(g_exact[k], rel=0.05), k
    with pytest.raises(jaxmps.ConfigError, match="per-realisation"):
        cal.Objective(case, loss, FIT, N, estimator=est).members(values)


def test_loss_of_the_mean_trace_is_the_loss_of_the_interpolated_mean(tank):
    """Combine.LOSS_OF_MEAN: the realisations' traces, interpolated onto the nominal grid and
    averaged, against the reference there; differentiable like the mean of the losses."""
    case, ref = tank
    loss = cal.TraceLoss("bottom_pressure", ref, window=0.004)
    reals = cal.Realisations(2, spread=0.04, combine=cal.Combine.LOSS_OF_MEAN)
    obj = cal.Objective(case, loss, FIT, N, estimator=cal.Exact(reals))
    values = {"a0": 0.12, "a1": 0.8}
    val, g, _ = obj(values)
    tr = obj.traces(values)
    times, nominal = obj.parts.times, obj.parts.nominal
    mean = np.mean([np.interp(nominal, t, np.asarray(v)) for t, v in zip(times, tr["bottom_pressure"])], 0)
    st, d = loss.arrays(nominal, case.dt)
    assert val == pytest.approx(float(cal.value(jnp.asarray(mean), st, d)), rel=1e-12)
    assert all(np.isfinite(v) for v in g.values())
