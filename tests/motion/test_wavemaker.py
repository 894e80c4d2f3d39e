"""Piston wave-maker: paddle laws against their analytic properties, moving walls inside the
compiled step, the gap-free reef bed, input validation, and a coarse solitary wave against
first-order theory (the full measurement is ``benchmarks/validation/solitary_wave.py``)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps.analysis import waves
from jaxmps.cases import boundaries, flume, probes
from jaxmps.cli import main
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError
from jaxmps.motion.paddles import LAWS, goring_solve, solitary_constants
from jaxmps.run import ensemble as run_ensemble

G, h = 9.81, 0.2
HEIGHTS = (0.02, 0.035, 0.05, 0.06, 0.07)


def _prm(**kw):
    return jaxmps.make_params(**kw)


# ------------------------------------------------------------------------------------------------
# paddle laws (no simulation)

#: the laws aimed at a height H, their target wave's k (1/m) and stroke (m) at (H, h)
SOLITARY = {
    "goring": (lambda H: np.sqrt(3 * H / (4 * h**3)), lambda H: np.sqrt(16 * H * h / 3)),
    "rayleigh": (lambda H: np.sqrt(3 * H / (4 * h**2 * (h + H))),
                 lambda H: np.sqrt(16 * H * (h + H) / 3)),
}


@pytest.mark.parametrize("name", sorted(SOLITARY))
@pytest.mark.parametrize("H", HEIGHTS)
def test_solitary_paddle_law_analytic_properties(H, name):
    """Goring's law aimed at Boussinesq's wave (goring) or Rayleigh's wider one (rayleigh, whose
    k is smaller by sqrt(1 + H/h)): the Newton residual at round-off, X(inf) = S (sqrt(16Hh/3),
    and sqrt(16H(h + H)/3)), and the paddle moves with the depth-averaged velocity of the target
    wave at the paddle, dX/dt = c eta/(h + eta), with eta the analytic H sech^2(k(x - ct - x0)),
    x0 = -3.8/k, evaluated at x = X(t)."""
    theory = LAWS[name].theory
    k, c, S, T = solitary_constants(H, h, G, theory)
    assert k == pytest.approx(SOLITARY[name][0](H), rel=1e-12)
    assert S == pytest.approx(SOLITARY[name][1](H), rel=1e-12)
    t = jnp.linspace(0.0, 1.5 * T, 301)
    X, chi, res = goring_solve(t, jnp.asarray(H), jnp.asarray(h), G, theory=theory)
    assert float(jnp.max(jnp.abs(res))) < 1e-13 * S
    X_inf, _, _ = goring_solve(jnp.asarray(20 * T), jnp.asarray(H), jnp.asarray(h), G,
                               theory=theory)
    assert float(X_inf) == pytest.approx(S, rel=1e-12)
    assert float(X[-1]) > 0.998 * S  # the stroke is essentially complete after T
    law, prm = LAWS[name], _prm(paddle_H=H, paddle_h=h)
    U = jax.vmap(lambda s: law.velocity(s, prm))(t)
    eta = H / np.cosh(k * (np.asarray(X) - c * np.asarray(t) + 3.8 / k)) ** 2
    np.testing.assert_allclose(np.asarray(U), c * eta / (h + eta), rtol=1e-10, atol=1e-14)
    # and U is the time derivative of X (central differences, O(dt^2))
    d = 1e-5
    fd = (jax.vmap(lambda s: law.position(s + d, prm))(t[1:])
          - jax.vmap(lambda s: law.position(s - d, prm))(t[1:])) / (2 * d)
    np.testing.assert_allclose(np.asarray(fd), np.asarray(U[1:]), rtol=1e-6, atol=1e-9)
    # a solitary wave of crest speed c H/(h + H): the paddle's peak speed
    assert float(jnp.max(U)) == pytest.approx(c * H / (h + H), rel=1e-3)


@pytest.mark.parametrize("name", sorted(SOLITARY))
def test_solitary_paddle_stroke_is_differentiable_in_H(name):
    """The traced target height has a gradient through the Newton iterations: d X(inf)/dH equals
    dS/dH, S / (2H) for goring and S (h + 2H) / (2H (h + H)) for rayleigh."""
    H = 0.05
    _, _, S, T = solitary_constants(H, h, G, LAWS[name].theory)
    f = lambda HH: LAWS[name].position(jnp.asarray(20 * T), _prm(paddle_H=HH, paddle_h=h))
    dS = S / (2 * H) if name == "goring" else S * (h + 2 * H) / (2 * H * (h + H))
    assert float(jax.grad(f)(jnp.asarray(H))) == pytest.approx(dS, rel=1e-8)


def test_unknown_solitary_theory_is_refused():
    with pytest.raises(ValueError, match="unknown solitary-wave theory 'kdv'"):
        solitary_constants(0.05, h, G, "kdv")


@pytest.mark.parametrize("name", ["stroke", "linear", "cycloid"])
def test_stroke_laws_position_and_velocity(name):
    """X(0) = 0, X(t0) = A and X = A after; the velocity is the derivative of the position
    (central differences away from the ends, where linear's velocity jumps)."""
    A, t0 = 0.23, 1.2
    law, prm = LAWS[name], _prm(paddle_A=A, paddle_t0=t0)
    pos = jax.vmap(lambda s: law.position(s, prm))
    vel = jax.vmap(lambda s: law.velocity(s, prm))
    assert float(law.position(jnp.asarray(0.0), prm)) == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(np.asarray(pos(jnp.asarray([t0, 1.5 * t0, 10 * t0]))), A, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(vel(jnp.asarray([1.5 * t0, 10 * t0]))), 0.0, atol=1e-15)
    t = jnp.linspace(0.02 * t0, 0.98 * t0, 97)
    d = 1e-6
    fd = (pos(t + d) - pos(t - d)) / (2 * d)
    np.testing.assert_allclose(np.asarray(fd), np.asarray(vel(t)), rtol=1e-6, atol=1e-8)
    # displaced distance = integral of the velocity
    tt = np.linspace(0, t0, 20001)
    assert np.trapezoid(np.asarray(vel(jnp.asarray(tt))), tt) == pytest.approx(A, rel=1e-4)


def test_flume_case_with_the_rayleigh_paddle():
    """The case's default law is rayleigh: the flume is built with it moving the paddle block,
    and the case records the law's target wave (k, stroke) beside Goring's."""
    H = 0.07
    case = jaxmps.make_case("solitary_wave", dx=0.04, model="ip1", H=H)
    st = case.settings
    hb = st["depth_built"]
    assert case.cfg.motions[0].law == LAWS["rayleigh"]
    assert st["wave_theory"] == "rayleigh"
    assert st["wave_k"] == pytest.approx(np.sqrt(3 * H / (4 * hb**2 * (hb + H))), rel=1e-12)
    assert st["paddle_stroke"] == pytest.approx(st["goring_stroke"] * np.sqrt(1 + H / hb),
                                                rel=1e-12)


def test_default_stroke_matches_the_wave_volume_and_peak_speed():
    """A = 2H/(kh) (displaced volume = wave volume); the half-cosine's peak speed equals
    Goring's c H/(h + H)."""
    H = 0.05
    k, c, S, _ = solitary_constants(H, h, G)
    A, t0 = flume.default_stroke(H, h)
    assert A * h == pytest.approx(2 * H / k, rel=1e-12)
    assert np.pi * A / (2 * t0) == pytest.approx(c * H / (h + H), rel=1e-12)


def test_pulse_width_of_a_solitary_wave_and_of_a_wider_pulse():
    """FWHM of H sech^2((t - t_c)/tau) is 2 arccosh(sqrt 2) tau (sampled every 1 ms, read to
    1 %: the 0.05 s moving average widens it slightly); a pulse twice as wide reads twice
    that, and a second, lower hump does not join the first."""
    k, c, _, _ = solitary_constants(0.05, h, G)
    tau = 1.0 / (k * c)
    t = np.arange(0.0, 6.0, 1e-3)
    eta = 0.05 / np.cosh((t - 2.0) / tau) ** 2
    exact = 2 * np.arccosh(np.sqrt(2)) * tau
    assert waves.pulse_width(t, eta) == pytest.approx(exact, rel=0.01)
    assert waves.pulse_width(t, eta, window=1e-3) == pytest.approx(exact, rel=1e-3)
    wide = 0.05 / np.cosh((t - 2.0) / (2 * tau)) ** 2
    assert waves.pulse_width(t, wide, window=1e-3) == pytest.approx(2 * exact, rel=1e-3)
    two = eta + 0.02 / np.cosh((t - 4.5) / tau) ** 2
    assert waves.pulse_width(t, two, window=1e-3) == pytest.approx(exact, rel=1e-3)


@pytest.mark.parametrize("H_true", (0.035, 0.05, 0.07))
def test_fitted_height_reads_through_particle_gauge_noise(H_true):
    """A synthetic gauge record of a solitary wave of height H_true (sampled every 1 ms) with the
    noise of a particle gauge (steps of half a spacing, l0 = 0.01, on 20 % of samples, plus
    1 mm white noise): the fitted height is within 1 % of H_true and its time within 5 ms,
    from a start guess H = 0.05 m; on the clean record it is exact to 0.05 % (its grid step)."""
    k, c, _, _ = solitary_constants(H_true, h, G)
    t = np.arange(0.0, 5.0, 1e-3)
    eta = H_true / np.cosh(k * c * (t - 2.5)) ** 2
    rng = np.random.default_rng(3)
    noisy = (eta + 0.005 * (rng.random(t.size) < 0.2) * rng.choice([-1.0, 1.0], t.size)
             + 0.001 * rng.standard_normal(t.size))
    clean = waves.fit_height(t, eta, 0.05, h, 2.45)
    assert abs(clean["height"] / H_true - 1) < 5e-4 and abs(clean["time"] - 2.5) < 1e-3, clean
    fit = waves.fit_height(t, noisy, 0.05, h, 2.47)
    assert abs(fit["height"] / H_true - 1) < 0.01, fit
    assert abs(fit["time"] - 2.5) < 5e-3, fit
    m = waves.profile_metrics(t, noisy, 0.05, h)
    assert m["crest_fit"] == pytest.approx(waves.fit_height(t, noisy, 0.05, h, m["crest_time"])["height"])


def test_traces_are_read_against_the_paddle_laws_own_wave():
    """An exact Rayleigh wave (H = 0.07 m, 1 ms samples) read with ``theory="rayleigh"``: fitted
    height exact to the fit's 0.05 % grid step, RMS against the aligned profile ~0, celerity fit
    over four gauges exact. Read as a Boussinesq wave (18 % narrower) the shape no longer fits:
    the RMS is 6 % of H and the fitted height 1.75 % high, so the comparison hinges on it."""
    H = 0.07
    k, c, _, _ = solitary_constants(H, h, G, "rayleigh")
    t = np.arange(0.0, 6.0, 1e-3)
    xs = np.array([1.0, 2.0, 3.0, 4.0])
    traces = H / np.cosh(k * (xs[:, None] - c * t[None, :] + 3.8 / k)) ** 2
    m = waves.profile_metrics(t, traces[1], H, h, theory="rayleigh")
    assert abs(m["crest_fit_error"]) < 5e-4 and m["rms_over_H"] < 2e-3, m
    assert m["crest_time"] == pytest.approx(waves.crest_time(2.0, H, h, theory="rayleigh"), abs=2e-3)
    cf = waves.celerity_fit(t, traces, xs, H, h, theory="rayleigh")
    assert abs(cf["celerity_error"]) < 1e-3, cf
    mb = waves.profile_metrics(t, traces[1], H, h)
    assert mb["rms_over_H"] > 0.03 and mb["crest_fit_error"] > 0.01, mb


def test_noise_ahead_of_and_across_the_crest():
    """``noise_ahead`` / ``noise_crest`` of :func:`waves.profile_metrics` on an exact Rayleigh wave
    (H = 0.035 m, 5 ms samples, the stored traces' rate): ~0 without noise; an 8 Hz ripple of
    amplitude a = 0.5 mm riding only on the crest (|t - t_c| < 1.5 tau) reads a / sqrt(2) across
    the crest, to the tau/2 moving average's sidelobe (1.6 periods of 8 Hz: +12 %), and nothing
    ahead; the same ripple everywhere reads a / sqrt(2) ahead as well."""
    H = 0.035
    k, c, _, _ = solitary_constants(H, h, G, "rayleigh")
    tau = 1.0 / (k * c)
    t = np.arange(0.0, 6.0, 5e-3)
    tc = 3.0
    wave = H / np.cosh((t - tc) / tau) ** 2
    quiet = waves.profile_metrics(t, wave, H, h, theory="rayleigh")
    assert quiet["noise_ahead"] < 2e-6 and quiet["noise_crest"] < 2e-5, quiet
    a = 5e-4
    ripple = a * np.sin(2 * np.pi * 8.0 * t)
    on_crest = waves.profile_metrics(t, wave + ripple * (np.abs(t - tc) < 1.5 * tau), H, h,
                                     theory="rayleigh")
    assert on_crest["noise_crest"] == pytest.approx(a / np.sqrt(2), rel=0.2), on_crest
    assert on_crest["noise_ahead"] < 0.05 * a, on_crest
    everywhere = waves.profile_metrics(t, wave + ripple, H, h, theory="rayleigh")
    assert everywhere["noise_ahead"] == pytest.approx(a / np.sqrt(2), rel=0.1), everywhere


def test_noise_bias_of_the_crest_reading():
    """``waves.noise_bias``: without noise every piece reads the clean wave (crest lowered only by
    its moving average, the fit exact to its grid); with white noise of 0.1 H the maximum reads
    high on average while the least-squares height stays unbiased; a record shorter than the
    wave's 4 tau window is an error."""
    from jaxmps.motion.paddles import solitary_constants

    H, h = 0.05, 0.2
    k, c, _, _ = solitary_constants(H, h, 9.81)
    tau = 1.0 / (k * c)
    t = np.arange(0.0, 2.0, 0.02)
    n_win = len(np.arange(0.0, 4.0 * tau + 0.01, 0.02))
    quiet = waves.noise_bias(t, np.zeros_like(t), H, h, t_from=0.3)
    assert quiet["pieces"] == len(t) - n_win + 1 - int(np.searchsorted(t, 0.3))
    assert quiet["crest_mean"] == pytest.approx(quiet["crest_clean"], abs=1e-12)
    assert -0.01 < quiet["crest_clean"] < 0.0
    assert abs(quiet["fit_mean"]) < 1e-3
    assert waves.noise_bias(t, np.zeros_like(t), H, h, every=0.1)["pieces"] == len(
        range(0, len(t) - n_win + 1, 5))
    noisy = waves.noise_bias(t, np.random.default_rng(3).normal(0.0, 0.1 * H, t.shape), H, h)
    assert noisy["crest_mean"] > quiet["crest_clean"] + 0.03
    assert abs(noisy["fit_mean"]) < 0.5 * noisy["crest_mean"]
    assert noisy["crest_min"] < noisy["crest_mean"] < noisy["crest_max"]
    assert quiet["crest_miss"] == 0.0 and quiet["fit_miss"] == 0.0
    assert 0.0 < noisy["crest_miss"] <= 1.0 and noisy["fit_miss"] < noisy["crest_miss"]
    # Rayleigh's wave is wider: its window (4 tau) holds more samples, so fewer pieces fit
    wide = waves.noise_bias(t, np.zeros_like(t), H, h, theory="rayleigh")
    assert wide["pieces"] < waves.noise_bias(t, np.zeros_like(t), H, h)["pieces"]
    assert abs(wide["fit_mean"]) < 1e-3 and -0.01 < wide["crest_clean"] < 0.0
    with pytest.raises(ValueError, match="shorter than 4 tau"):
        waves.noise_bias(t[:20], np.zeros(20), H, h)


# ------------------------------------------------------------------------------------------------
# the volume gauge on synthetic particle sets (no simulation)

def _lattice_state(x, z):
    from types import SimpleNamespace
    n = len(x)
    return SimpleNamespace(position=jnp.stack([jnp.asarray(x), jnp.asarray(z)], 1),
                           active=jnp.ones(n, bool), kind=jnp.full(n, Kind.FLUID, jnp.int8))


def _exact_flume_run(H, t_end, L=6.0, gauges=(1.0, 3.0, 4.0), case="solitary_wave", dt=1e-3,
                     bump=0.0):
    """A stand-in for a finished flume run: every volume gauge records Rayleigh's wave of height H
    starting where the paddle law starts it (``waves.crest_time``), plus its reflection from the
    end wall at L (the image wave from 2L - x, made 30 % higher so that a reading that does not
    stop before the reflection picks it), sampled every ``dt`` s; ``bump`` adds a narrow pulse of
    that height (m, sd 0.05 s) on the crest at 2 m, a stand-in for one realisation's noise."""
    from types import SimpleNamespace

    k, c, _, _ = solitary_constants(H, h, G, "rayleigh")
    t = np.arange(0.0, t_end, dt)

    def eta(x):
        tc, tr = (waves.crest_time(y, H, h, theory="rayleigh") for y in (x, 2 * L - x))
        e = H / np.cosh(k * c * (t - tc)) ** 2 + 1.3 * H / np.cosh(k * c * (t - tr)) ** 2
        return e + (bump * np.exp(-0.5 * ((t - tc) / 0.05) ** 2) if x == 2.0 else 0.0)

    probes = {"volume_WH": (t, eta(2.0))} | {f"volume_{n}": (t, eta(x)) for n, x in enumerate(gauges, 1)}
    settings = dict(bottom="flat", paddle_law="rayleigh", H=H, depth_built=h, flume_length=L,
                    wave_theory="rayleigh", gauges=gauges)
    return SimpleNamespace(case=case, settings=settings, probes=probes), c


def test_wave_readings_of_exact_records_skip_the_reflection_and_unpassed_gauges():
    """waves.wave_readings (the CLI's solitary-wave line) on exact sech^2 records: the crest at
    2 m and the fitted height within 0.3 % of H, the celerity within 0.3 % of sqrt(g(h + H)),
    read to the farthest gauge the crest has passed (4 m for a 9 s record, 3 m for 4.2 s),
    never to the reflection that comes back along the 6 m flume; a record that ends before the
    crest passes 2 m says how long to run, and other cases get None."""

    for t_end, x_b in ((9.0, 4.0), (4.2, 3.0)):
        run, c = _exact_flume_run(0.05, t_end)
        w = waves.wave_readings(run)
        assert w["complete"] and w["x_b"] == x_b, w
        assert abs(w["crest_error"]) < 3e-3 and abs(w["crest_fit_error"]) < 3e-3, w
        assert abs(w["celerity_error"]) < 3e-3 and w["celerity_theory"] == pytest.approx(c), w
        assert f"{x_b:g} m" in waves.summary_line(run) and "% of H" in waves.summary_line(run)
        assert "--preset corrected" not in waves.summary_line(run)  # on target: no advice
    # a wave 10 % low from the study's gradient gets the validated setting named; with the
    # corrected gradient the same miss gets no such advice
    run.probes = {k: (t, 0.9 * e) for k, (t, e) in run.probes.items()}
    assert "--preset corrected" in waves.summary_line(run) and "(-10." in waves.summary_line(run)
    run.settings["grad_correction"] = 1.0
    assert "--preset corrected" not in waves.summary_line(run)
    run, _ = _exact_flume_run(0.05, 2.5)
    w = waves.wave_readings(run)
    assert not w["complete"] and 2.5 < w["t_needed"] < 3.5, w
    assert f"--t-end {w['t_needed']:.2f}" in waves.summary_line(run)
    run, _ = _exact_flume_run(0.05, 2.5, case="dam_break")
    assert waves.wave_readings(run) is None and waves.summary_line(run) is None


def test_ensemble_readings_average_the_realisations_noise_down():
    """waves.ensemble_readings on three stand-in realisations, sampled at the steps of
    realisation_steps (1e-3 s +- 1 %), whose 2 m crests carry +6 %, -6 % and 0 % of H of
    'noise': the runs' crest errors read those, with their mean near 0 and sd near 6 %; the
    mean record (interpolated onto the first run's times) reads the clean crest within 0.5 %;
    the celerity is the wave's; a run that ends too early leaves the ensemble incomplete."""

    H = 0.05
    steps = run_ensemble.realisation_steps(1e-3, 3, 0.02)
    assert steps == pytest.approx([0.99e-3, 1e-3, 1.01e-3])
    assert run_ensemble.realisation_steps(1e-3, 1) == [1e-3]
    for bad in (dict(n=0), dict(n=2, spread=0.0), dict(n=2, spread=0.3)):
        with pytest.raises(ValueError):
            run_ensemble.realisation_steps(1e-3, **bad)
    runs = [_exact_flume_run(H, 9.0, dt=dt, bump=b * H)[0]
            for dt, b in zip(steps, (0.06, -0.06, 0.0))]
    e = waves.ensemble_readings(runs)
    assert e["n"] == 3 and e["complete"]
    crest = e["stats"]["crest_error"]
    assert crest["values"] == pytest.approx([0.06, -0.06, 0.0], abs=0.01), crest
    assert abs(crest["mean"]) < 0.01 and crest["sd"] == pytest.approx(0.06, abs=0.01)
    assert crest["se"] == pytest.approx(crest["sd"] / np.sqrt(3))
    assert abs(e["mean_record"]["crest_error"]) < 5e-3, e["mean_record"]
    assert abs(e["mean_record"]["celerity_error"]) < 3e-3
    line = waves.ensemble_line(e)
    assert line.startswith("3 realisations") and "runs +5.6 -5.9" in line and "the mean record" in line
    short = waves.ensemble_readings(runs[:2] + [_exact_flume_run(H, 2.5)[0]])
    assert not short["complete"] and "not every run" in waves.ensemble_line(short)
    assert waves.ensemble_readings([_exact_flume_run(H, 9.0, case="dam_break")[0]]) is None


@pytest.mark.parametrize("sigma", [1.0, 1.5, 2.0])
def test_gauge_window_is_a_partition_of_unity_on_the_lattice(sigma):
    """l0 sum_k K(k l0 + delta - x_g) = 1 within the 5-sigma cut (6e-7) for any offset delta."""
    l0 = 0.01
    for delta in np.random.default_rng(int(4 * sigma)).uniform(0, l0, 7):
        x = np.arange(-50, 51) * l0 + delta
        w = probes.gauge_window(x, 0.0, sigma * l0)
        assert l0 * float(np.sum(w)) == pytest.approx(1.0, abs=3e-6)


def test_volume_gauge_reads_the_water_volume_not_the_surface_particles():
    """On a still lattice (20 rows, l0 = 0.01) the gauge reads its depth; particles moved up or
    down within their column do not change it; one more row of particles reads +l0; a horizontal
    compression x = X + eps sin(kX) reads h (integral of K(X + eps sin kX - x_g) dX - 1), the
    continuity solution smoothed by the window (quadrature on a 100x finer grid), within 0.1 % of
    its amplitude h eps k (a compact cos^2 window of 4 l0 misses it by 4 %)."""
    l0, rows, b = 0.01, 20, 0.015
    X, Z = np.meshgrid(np.arange(-100, 101) * l0, np.arange(1, rows + 1) * l0, indexing="ij")
    X, Z = X.ravel(), Z.ravel()
    g = probes.VolumeGauge("v", 0.003, b, l0 * l0, 0.0)
    h = rows * l0
    assert float(g(_lattice_state(X, Z), None)) == pytest.approx(h, abs=1e-6 * h)
    swell = Z + np.where(Z > h - 2.5 * l0, np.random.default_rng(0).uniform(0, 0.5 * l0, Z.shape), 0)
    assert float(g(_lattice_state(X, swell), None)) == float(g(_lattice_state(X, Z), None))
    top = np.arange(-100, 101) * l0
    more = _lattice_state(np.concatenate([X, top]), np.concatenate([Z, np.full(top.shape, h + l0)]))
    assert float(g(more, None)) == pytest.approx(h + l0, abs=1e-6 * h)
    eps, k = 0.2 * l0, 2 * np.pi / 0.5
    for x_g in (0.0, 0.06, 0.125):
        gx = probes.VolumeGauge("v", x_g, b, l0 * l0, h)
        eta = float(gx(_lattice_state(X + eps * np.sin(k * X), Z), None))
        Xf = np.arange(-1.0, 1.0, l0 / 100)
        ref = h * (np.sum(probes.gauge_window(Xf + eps * np.sin(k * Xf), x_g, b)) * l0 / 100 - 1)
        assert abs(ref) > 0.5 * h * eps * k * abs(np.cos(k * x_g)) - 1e-12
        assert eta == pytest.approx(ref, abs=0.001 * h * eps * k)


def test_flume_volume_gauges_read_zero_at_rest():
    """Each gauge of the solitary_wave case has a volume twin whose reference is the still water
    it covers (h here, on the flat bed)."""
    case = jaxmps.make_case("solitary_wave", dx=0.04, flume_length=3.0, gauges=(2.5,))
    vols = {p.name: p for p in case.probes if isinstance(p, probes.VolumeGauge)}
    assert sorted(vols) == ["volume_1", "volume_WH"]
    for p in vols.values():
        assert p.reference == pytest.approx(case.settings["depth_built"], rel=1e-5)
        assert float(p(case.state, case.cfg)) == pytest.approx(0.0, abs=1e-12)

# ------------------------------------------------------------------------------------------------
# geometry and validation

def _reef_walls(l0=0.02):
    z_b = boundaries.reef_bed(3.0, 0.2, 0.10)
    solid = lambda x, z: z <= z_b(x) + 1e-12
    pos, kinds = boundaries.solid_region((2.5, 5.0), (-0.06, 0.4), l0, solid, 2, 2)
    return pos, kinds, z_b, l0


def test_reef_bed_has_no_leak_gap():
    """The 1:5 reef slope (toe 3.0 m, rise 0.10 m) on the lattice is a staircase: each column's
    top wall node lies within one spacing below the true bed line, neighbouring tops differ by at
    most one spacing (each step closed by the filled column below it, so the wetted boundary is
    a chain of particles one spacing apart: nothing of diameter l0 passes), every column has the
    full wall + dummy thickness (4 nodes) under its top, and no wall node is above the bed."""
    pos, kinds, z_b, l0 = _reef_walls()
    ix = np.rint(pos[:, 0] / l0).astype(int)
    iz = np.rint(pos[:, 1] / l0).astype(int)
    cells = set(zip(ix.tolist(), iz.tolist()))
    cols = sorted(i for i in set(ix.tolist()) if 2.6 < i * l0 < 4.9)
    top = {i: max(z for (ii, z) in cells if ii == i) for i in cols}
    for i in cols:
        assert z_b(i * l0) - l0 < top[i] * l0 <= z_b(i * l0) + 1e-9
        assert all((i, top[i] - m) in cells for m in range(4))
        assert kinds[(ix == i) & (iz == top[i])][0] == Kind.WALL
    assert max(abs(top[a] - top[b]) for a, b in zip(cols[:-1], cols[1:])) <= 1
    assert np.all(pos[:, 1] <= z_b(pos[:, 0]) + 1e-9)
    assert set(np.unique(kinds)) == {Kind.WALL, Kind.DUMMY}


def test_no_particle_leaks_through_the_reef():
    """Dynamic check: a solitary wave (H = 0.07 m, dx = 0.04, BP) runs up a 1:5 reef slope whose
    toe is 0.5 m from the paddle; no fluid particle ever gets below the staircase bed."""
    case = jaxmps.make_case("solitary_wave", dx=0.04, dt=4e-3, H=0.07, bottom="reef",
                            reef_toe=0.5, reef_rise=0.1, flume_length=2.1, gauges=(1.0,))
    run = jaxmps.simulate(case, t_end=1.6, every=40)
    assert run.summary["status"] == 0
    fluid = np.asarray(case.state.kind) == Kind.FLUID
    z_b = boundaries.reef_bed(0.5, 0.2, 0.1)
    pos = run.frames["position"][:, fluid]
    l0 = case.cfg.l0
    top = np.floor(z_b(pos[..., 0]) / l0 + 1e-9) * l0  # staircase top node under x
    assert np.min(pos[..., 1] - top) > 0.4 * l0
    tp, e = run.probes["gauge_1"]
    assert e.max() > 0.03  # the wave did run up onto the reef flat (x = 1.0 m)


def test_hex_lattice_reference_values():
    """The hex lattice of one particle per l0^2: nearest spacing a = sqrt(2/sqrt 3) l0, rows
    sqrt(3)/2 a apart (area per node a * row = l0^2). At r_e = 2.1 l0 its PND sums the six
    neighbours at a and the six at sqrt(3) a (the next shell, 2a = 2.149 l0, is outside)."""
    from jaxmps.core.config import HEX_ROW, HEX_SPACING, lattice_offsets, lattice_reference

    a = HEX_SPACING
    assert a * HEX_ROW == pytest.approx(1.0, rel=1e-14)
    ref = lattice_reference(2.1, lattice="hex")
    assert ref["N0"] == 12
    assert ref["n0"] == pytest.approx(6 * (2.1 / a - 1) + 6 * (2.1 / (np.sqrt(3) * a) - 1), rel=1e-12)
    off = lattice_offsets(3.1, lattice="hex")
    r = np.hypot(off[:, 0], off[:, 1])
    assert np.allclose(np.sort(r)[:6], a) and np.sum(np.isclose(r, a)) == 6  # six nearest
    assert np.allclose(np.sum(off, axis=0), 0.0, atol=1e-12)  # a symmetric neighbourhood
    assert lattice_reference(2.1)["n0"] == pytest.approx(6.5396969619670, rel=1e-12)  # square unchanged
    with pytest.raises(ValueError, match="two-dimensional"):
        lattice_offsets(2.1, dim=3, lattice="hex")


def _pnd_all(pos, l0, re=2.1):
    """(N,) PND of every particle over all particles at radius re l0 (brute force)."""
    d = np.sqrt(np.sum((pos[:, None, :] - pos[None, :, :]) ** 2, axis=-1))
    w = np.where((d > 1e-12) & (d < re * l0), re * l0 / np.maximum(d, 1e-30) - 1.0, 0.0)
    return w.sum(axis=1)


@pytest.mark.parametrize("name, keys", [
    ("solitary_wave", dict(flume_length=2.5, gauges=(1.5,))),
    ("standing_wave", dict(a=0.0)),
])
def test_hex_flume_and_tank_give_every_inner_particle_the_full_neighbourhood(name, keys):
    """``lattice='hex'``: fluid, floor, paddle and end wall (or side walls) are one hex lattice,
    cut at the square cases' wall faces. Every fluid particle below the top two rows then has
    exactly the lattice PND n0 (no gap at a wall, no overlap at a corner or under the paddle),
    no two particles are closer than the hex spacing, the depth is whole rows, and the water
    holds one particle per l0^2 of its area."""
    from jaxmps.core.config import HEX_ROW, HEX_SPACING

    l0 = 0.02
    case = jaxmps.make_case(name, dx=l0, lattice="hex", **keys)
    assert case.cfg.lattice == "hex"
    pos, kind = np.asarray(case.state.position), np.asarray(case.state.kind)
    fluid = kind == Kind.FLUID
    n = _pnd_all(pos, l0)[fluid] / case.cfg.n0_pnd
    z = pos[fluid, 1]
    inner = z < z.max() - 1.5 * HEX_ROW * l0
    assert np.max(np.abs(n[inner] - 1.0)) < 1e-12
    d = np.sqrt(np.sum((pos[:, None] - pos[None]) ** 2, axis=-1)) + np.eye(len(pos))
    assert d.min() == pytest.approx(HEX_SPACING * l0, rel=1e-9)
    depth = case.settings["depth_built"]
    assert depth / (HEX_ROW * l0) == pytest.approx(round(depth / (HEX_ROW * l0)), abs=1e-9)
    assert abs(depth - 0.2) <= 0.5 * HEX_ROW * l0
    # water volume between the wall faces, to one node per row (a row ends where its next node
    # would come within a quarter spacing of a wall face)
    span = keys["flume_length"] - l0 if name == "solitary_wave" else case.settings["length"]
    rows = round(depth / (HEX_ROW * l0))
    assert fluid.sum() * l0**2 == pytest.approx(depth * span, abs=rows * l0**2)
    if name == "solitary_wave":  # the paddle: one contiguous block of walls and dummies
        a, b = case.settings["paddle_slots"]
        assert set(np.unique(kind[a:b])) == {Kind.WALL, Kind.DUMMY}
        assert pos[a:b, 0].max() <= 0.5 * l0 + 0.25 * HEX_SPACING * l0 + 1e-12


def test_hex_lattice_is_for_flat_flumes_only():
    with pytest.raises(ConfigError, match="flat flumes only"):
        jaxmps.make_case("solitary_wave", dx=0.04, lattice="hex", bottom="reef")
    with pytest.raises(ConfigError, match="lattice"):
        jaxmps.make_case("solitary_wave", dx=0.04, lattice="triangle")


@pytest.mark.parametrize("overrides, match", [
    ({"H": 0.16}, "breaking"),
    ({"H": 0.2}, "breaking"),
    ({"h": -0.2}, "depth must be positive"),
    ({"H": -0.05}, "height must be positive"),
    ({"paddle_law": "stroke", "A": -0.1}, "backwards off the flume"),
    ({"paddle_law": "stroke", "A": 2.0, "flume_length": 3.0, "gauges": (1.0,)}, "through the water"),
    ({"gauges": (7.0,)}, "not inside the flume"),
    ({"flume_length": -1.0}, "positive"),
    ({"paddle_H": 0.05}, "set H instead"),
])
def test_bad_input_is_a_clear_config_error(overrides, match):
    with pytest.raises(ConfigError, match=match):
        jaxmps.make_case("solitary_wave", dx=0.04, **overrides)


def test_cli_bad_wave_input_exits_2(capsys, tmp_path):
    code = main(["run", "solitary_wave", "--dx", "0.04", "--set", "H=0.17", "--quiet",
                 "--out", str(tmp_path / "x.h5")])
    err = capsys.readouterr().err
    assert code == 2 and "breaking" in err and "Traceback" not in err


# ------------------------------------------------------------------------------------------------
# moving walls in the compiled step: one shared coarse wave run

H_RUN, X_A, X_B, LENGTH = 0.07, 1.0, 1.8, 2.6


@pytest.fixture(scope="module")
def wave_case():
    """Goring's paddle, H = 0.07 m on h = 0.2 m, dx = 0.025 (8 layers of water), IP1, a 2.6 m
    flume, gauges at 1.0 m (gauge_1) and 1.8 m (gauge_2); the end-wall reflection reaches the
    1.8 m gauge after t = 2.3 s. The goring law, not the case's default rayleigh: its narrower
    pulse is read whole at 1.8 m before the reflection in this short flume (Rayleigh's, 16 %
    wider, would need a 3 m flume); the moving-wall machinery is the same for both, and the
    default law runs through the compiled step in ``notebooks/03_solitary_wave``."""
    return jaxmps.make_case("solitary_wave", dx=0.025, dt=2.5e-3, model="ip1", H=H_RUN,
                            flume_length=LENGTH, gauges=(X_A, X_B), paddle_law="goring")


@pytest.fixture(scope="module")
def wave_run(wave_case):
    return jaxmps.simulate(wave_case, t_end=2.3, every=40)


def test_paddle_follows_the_law_and_fixed_walls_stay(wave_case, wave_run):
    """Every paddle particle (wall and dummy) sits at rest + X(t) - X(0) and carries U(t) (float64
    round-off over 920 steps); paddle_x records the same; the fixed walls never move."""
    s0, s1 = wave_case.settings["paddle_slots"]
    law, prm = LAWS["goring"], wave_case.params
    s = wave_run.state
    t = s.time
    X = float(law.position(t, prm) - law.position(jnp.zeros_like(t), prm))
    x0, x1 = np.asarray(wave_case.state.position), np.asarray(s.position)
    np.testing.assert_allclose(x1[s0:s1, 0] - x0[s0:s1, 0], X, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(x1[s0:s1, 1], x0[s0:s1, 1])
    np.testing.assert_allclose(np.asarray(s.velocity)[s0:s1, 0], float(law.velocity(t, prm)),
                               rtol=1e-12)
    fixed = np.asarray(wave_case.state.kind) != Kind.FLUID
    fixed[s0:s1] = False
    np.testing.assert_array_equal(x1[fixed], x0[fixed])
    tp, xp = wave_run.probes["paddle_x"]
    ref = jax.vmap(lambda tt: law.position(tt, prm) - law.position(0.0 * tt, prm))(jnp.asarray(tp))
    np.testing.assert_allclose(xp, np.asarray(ref), atol=1e-12)
    assert xp[-1] > 0.95 * wave_case.settings["paddle_stroke"]


def test_mass_conserved_and_no_particle_through_the_paddle(wave_case, wave_run):
    """All fluid particles stay active, in front of the moving paddle face (at every saved
    frame), above the floor and before the end wall; the water volume (particle count) is
    unchanged."""
    kind = np.asarray(wave_case.state.kind)
    fluid = kind == Kind.FLUID
    s0 = wave_case.settings["paddle_slots"][0]
    assert wave_run.summary["status"] == 0
    assert np.all(np.asarray(wave_run.state.active)[fluid])
    assert np.all(wave_run.diagnostics["n_active"] == len(kind))
    pos = wave_run.frames["position"]
    gap = pos[:, fluid, 0] - pos[:, s0, 0][:, None]
    l0 = wave_case.cfg.l0
    assert gap.min() > 0.5 * l0
    assert pos[:, fluid, 1].min() > 0.5 * l0
    assert pos[:, fluid, 0].max() < LENGTH - 0.5 * l0


def test_coarse_solitary_wave_height_and_celerity(wave_case, wave_run):
    """dx = 0.025 (8 layers) is coarse; the targets of the issue are for dx = 0.01 (benchmark).
    Here: the crest at 1.8 m within 20 % of H, the celerity between 1.0 and 1.8 m within 6 % of
    sqrt(g(h + H)), the shape within 25 % RMS of the analytic sech^2 aligned by its crest, and
    still water ahead of the wave (measured values in the assert messages)."""
    t, e_a = wave_run.probes["gauge_1"]
    _, e_b = wave_run.probes["gauge_2"]
    th = wave_case.settings["wave_theory"]
    m = waves.profile_metrics(t, e_b, H_RUN, h, theory=th)
    mc = waves.wave_metrics(t, e_a, e_b, X_A, X_B, H_RUN, h, theory=th)
    info = {k: round(v, 4) for k, v in m.items()} | {"celerity_error": mc["celerity_error"]}
    print("coarse solitary wave:", info)
    assert abs(m["crest_error"]) < 0.20, info
    assert abs(m["crest_fit_error"]) < 0.20, info
    assert abs(mc["celerity_error"]) < 0.06, info
    assert m["rms_over_H"] < 0.25, info
    k, c, _, _ = solitary_constants(H_RUN, h, G, th)
    ahead = t < waves.crest_time(X_B, H_RUN, h, theory=th) - 4.5 / (k * c)
    assert np.max(np.abs(e_b[ahead])) < 0.3 * wave_case.cfg.l0 + 0.02 * H_RUN, info


def test_coarse_solitary_wave_volume_gauges(wave_case, wave_run):
    """The volume gauges (water volume over the gauge) on the same run: they read the still water
    ahead of the wave within 0.1 dx, give the same celerity within 6 %, and a crest below the
    highest-particle gauge's (which also sees the surface particles rise: at dx = 0.025 the
    volume crest is ~ -23 % against the highest particle's ~ -9 %); within 30 % of H here."""
    t, v_a = wave_run.probes["volume_1"]
    _, v_b = wave_run.probes["volume_2"]
    _, e_b = wave_run.probes["gauge_2"]
    th = wave_case.settings["wave_theory"]
    mv = waves.wave_metrics(t, v_a, v_b, X_A, X_B, H_RUN, h, theory=th)
    me = waves.profile_metrics(t, e_b, H_RUN, h, theory=th)
    info = {k: round(mv[k], 4) for k in ("crest_error", "crest_fit_error", "celerity_error")}
    print("coarse solitary wave, volume gauges:", info)
    k, c, _, _ = solitary_constants(H_RUN, h, G, th)
    ahead = t < waves.crest_time(X_B, H_RUN, h, theory=th) - 4.5 / (k * c)
    assert np.max(np.abs(v_b[ahead])) < 0.1 * wave_case.cfg.l0, info
    assert abs(mv["celerity_error"]) < 0.06, info
    assert abs(mv["crest_error"]) < 0.30 and abs(mv["crest_fit_error"]) < 0.30, info
    assert mv["crest"] < me["crest"], info


def test_ip2_sees_the_wall_velocity_in_its_divergence_source():
    """IP2's source is -div u*/dt, so a moving wall only pushes the water if its velocity is
    right. A piston started at constant speed U (linear law): after 0.1 s, the water next to the
    paddle moves with it (mean u_x within 15 % of U), and no water is behind the paddle."""
    U = 0.1
    case = jaxmps.make_case("solitary_wave", dx=0.04, dt=2e-3, model="ip2", paddle_law="linear",
                            A=0.1, t0=1.0, flume_length=2.2, gauges=(1.0,))
    run = jaxmps.simulate(case, t_end=0.1, every=50)
    s = run.state
    fluid = np.asarray(s.kind) == Kind.FLUID
    x, u = np.asarray(s.position), np.asarray(s.velocity)
    s0 = case.settings["paddle_slots"][0]
    near = fluid & (x[:, 0] - x[s0, 0] < 2.5 * case.cfg.l0) & (x[:, 1] < 0.15)
    assert near.sum() >= 6
    assert np.mean(u[near, 0]) == pytest.approx(U, rel=0.15)
    assert np.all(x[fluid, 0] > x[s0, 0])
    assert x[s0, 0] == pytest.approx(0.01, abs=1e-12)


# ------------------------------------------------------------------------------------------------
# standing wave (mode-1 sloshing): the probe, the frequency, the bad input

def test_standing_wave_mode_probe_reads_the_built_surface():
    """The probe is (2/L) int eta cos(k x') dx of the staircase: 0 on the still lattice (a = 0), and
    within half a spacing's rounding of a on the nearest-node staircase of h + a cos(k x')."""
    flat = jaxmps.make_case("standing_wave", dx=0.01, a=0.0, dtype=jnp.float64)
    assert float(flat.probes[0](flat.state, flat.cfg)) == pytest.approx(0.0, abs=1e-12)
    for dx, a in ((0.01, 0.01), (0.01, 0.02), (0.005, 0.01)):
        case = jaxmps.make_case("standing_wave", dx=dx, a=a, dtype=jnp.float64)
        got = float(case.probes[0](case.state, case.cfg))
        assert got == pytest.approx(case.settings["a_built"], rel=1e-9)
        assert abs(got - a) < 0.1 * dx
        assert case.settings["length"] == pytest.approx(case.settings["tank_width"] - dx)


def test_standing_wave_falls_at_the_linear_frequency():
    """IP1 at dx = 0.02 (10 layers): the surface released from h + a cos(k x) first crosses
    flat at T/4 of linear theory within 15 % (measured 1.095, i.e. 9.5 % late), and the trough
    half a period later stays below the initial amplitude (no energy gain; the measured -0.39
    is the scheme's damping, benchmarks/validation/standing_wave.py). Every particle stays in the tank."""
    case = jaxmps.make_case("standing_wave", dx=0.02, a=0.02, model="ip1", dtype=jnp.float64)
    T = case.settings["period"]
    run = jaxmps.simulate(case, t_end=0.7 * T, every=10**6)
    t, m = run.probes["mode"]
    res = waves.standing_wave_metrics(np.concatenate([[0.0], t]),
                                      np.concatenate([[case.settings["a_built"]], m]), T)
    assert abs(res["first_zero"] - 1.0) < 0.15
    assert -1.05 < res["trough"] < -0.1
    assert bool(np.all(run.state.active))


@pytest.mark.parametrize("overrides, match", [
    ({"a": 0.1}, "below half the depth"),
    ({"tank_width": 0.02}, "fewer than 4 spacings"),
    ({"h": 0.01}, "too coarse"),
    ({"a": 0.003}, "not resolved"),
])
def test_standing_wave_bad_input_is_a_clear_config_error(overrides, match):
    with pytest.raises(ConfigError, match=match):
        jaxmps.make_case("standing_wave", dx=0.01, **overrides)


def test_standing_wave_metrics_on_an_exact_cosine():
    """The metrics read a damped cosine a exp(-d t) cos(w t) back: zero crossing, period, extremes."""
    T = 0.75
    t = np.linspace(0.0, 1.5 * T, 3001)
    w = 2 * np.pi / T * 1.1
    d = 0.3
    a = 0.01 * np.exp(-d * t) * np.cos(w * t)
    r = waves.standing_wave_metrics(t, a, T)
    assert r["first_zero"] == pytest.approx(1 / 1.1, rel=1e-4)
    assert r["period_ratio"] == pytest.approx(1 / 1.1, rel=1e-4)
    assert r["trough"] == pytest.approx(-np.exp(-d * np.pi / w), rel=2e-3)
    assert r["peak"] == pytest.approx(np.exp(-d * 2 * np.pi / w), rel=2e-3)


def test_damped_mode_fit_reads_a_noisy_record_back_from_either_start():
    """The fit recovers w, the decay and the offset of A exp(-d t) cos(w t + phi) + B plus noise of
    1 % of A, for a rest start (phi = 0) and a velocity start (phi = -pi/2)."""
    t = np.linspace(0.0, 6.0, 3001)
    noise = 1e-4 * np.random.default_rng(0).normal(size=t.size)
    for phi in (0.0, -0.5 * np.pi):
        a = 0.01 * np.exp(-0.05 * t) * np.cos(2.1 * t + phi) + 2e-4 + noise
        r = waves.damped_mode_fit(t, a, 2.0)
        assert r["omega_ratio"] == pytest.approx(1.05, rel=1e-3)
        assert r["decay_rate"] == pytest.approx(0.05, abs=5e-3)
        assert r["offset"] == pytest.approx(2e-4, abs=2e-5)
        assert r["rms"] == pytest.approx(1e-4, rel=0.1)


def test_standing_wave_velocity_is_the_linear_potential_flow():
    """The start field of ``standing_wave.py --start velocity``: no flow through the walls
    (u = 0 at x' = 0, L) or the bed (w = 0 at z' = 0), w = a omega cos(k x') at the surface
    (eta_t of a sin(omega t) cos(k x')), and divergence-free (central differences: below
    1e-7 of the velocity gradients)."""
    L, h, a = 2.0, 0.2, 0.01
    k = np.pi / L
    om = waves.standing_wave_frequency(k, h)
    x = np.linspace(0.0, L, 41)

    def v(px, pz):
        return waves.standing_wave_velocity(np.stack([px, pz], 1), a, k, h, x0=0.005, z_bed=0.005)

    z = np.full_like(x, 0.005)  # the bed face
    assert np.allclose(v(np.full_like(x, 0.005), np.linspace(0.005, h, 41))[:, 0], 0.0, atol=1e-15)
    assert np.allclose(v(np.full_like(x, L + 0.005), np.linspace(0.005, h, 41))[:, 0], 0.0, atol=1e-15)
    assert np.allclose(v(x + 0.005, z)[:, 1], 0.0, atol=1e-15)
    top = v(x + 0.005, z + h)
    assert np.allclose(top[:, 1], a * om * np.cos(k * x), rtol=1e-12, atol=1e-15)
    e = 1e-5
    px, pz = np.random.default_rng(1).uniform(0, L, 50), np.random.default_rng(2).uniform(0, h, 50)
    div = ((v(px + e, pz)[:, 0] - v(px - e, pz)[:, 0]) + (v(px, pz + e)[:, 1] - v(px, pz - e)[:, 1])) / (2 * e)
    grad_scale = k * a * om / np.sinh(k * h)  # ~0.11 1/s
    assert np.max(np.abs(div)) < 1e-7 * grad_scale
