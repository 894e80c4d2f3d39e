"""Post-processing measures and experiment presets: sensor interpolation, roughness, trace
features, the geometric interior audit of surface flags."""
import numpy as np
import pytest

import jaxmps
from jaxmps.analysis import signals as analysis
from jaxmps.cases.probes import sensor_weights
from jaxmps.core.state import Kind, Surface


def test_sensor_weights_interpolate_and_average_linear_fields_exactly():
    z = np.arange(0.0, 0.1, 0.01)
    k, w = sensor_weights(z, 0.003, 0.0)
    assert list(k) == [0, 1] and np.allclose(w, [0.7, 0.3])
    f = 5.0 + 2.0 * z  # a linear pressure profile is sampled exactly by any patch
    for zc, size in [(0.003, 0.0), (0.037, 0.008), (0.05, 0.03)]:
        k, w = sensor_weights(z, zc, size)
        assert w.sum() == pytest.approx(1.0)
        assert np.dot(w, f[k]) == pytest.approx(5.0 + 2.0 * zc)


def test_roughness_of_noise_about_a_smooth_signal():
    t = np.arange(0, 2, 1e-3)
    smooth = 1000 * np.sin(2 * np.pi * 0.5 * t)
    noise = 50 * np.sin(2 * np.pi * 200 * t)  # period 5 ms, far below the 0.05 s window
    assert analysis.roughness(t, smooth, 0.2, 1.8) < 5.0
    assert analysis.roughness(t, smooth + noise, 0.2, 1.8) == pytest.approx(50 / np.sqrt(2), rel=0.05)
    with pytest.raises(ValueError, match="fewer than 2"):
        analysis.roughness(t, smooth, 5, 6)


def test_trace_features_of_a_synthetic_impact():
    t = np.linspace(0, 7, 7001)
    p = np.where(t > 2.5, 0.6, 0.0) + np.where((t > 2.5) & (t < 2.7), 2.0, 0.0)
    f = analysis.trace_features(t, p, threshold=0.1, peak_window=0.6, plateau=(4, 5.5),
                                noise_window=0.2)
    assert f["arrival"] == pytest.approx(2.5, abs=2e-3)
    assert f["peak"] == pytest.approx(2.6) and f["plateau"] == pytest.approx(0.6)
    assert f["noise"] == pytest.approx(0.0, abs=1e-12)


def test_geometric_interior_audit_on_a_lattice():
    l0 = 0.01
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10), indexing="ij"), -1).reshape(-1, 2) * l0
    active = np.ones(len(g), bool)
    cov = analysis.covered(g, active, l0)
    inner = (g[:, 0] > 1.5 * l0) & (g[:, 0] < 7.5 * l0) & (g[:, 1] > 1.5 * l0) & (g[:, 1] < 7.5 * l0)
    assert cov[inner].all()
    edge = np.isclose(g[:, 1], 9 * l0)
    assert not cov[edge].any()
    kind = np.full(len(g), Kind.FLUID, np.int8)
    surface = np.where(edge | inner, Surface.SURFACE, Surface.INNER)  # interior wrongly flagged
    assert analysis.misflagged_surface(g, kind, active, surface, l0) == int(inner.sum())


def test_lobovsky_preset_builds_the_experiment():
    case = jaxmps.make_case("dam_break", preset="lobovsky_h300", dx=0.04)
    assert case.settings["tank_width"] == 1.61 and case.settings["column_height"] == 0.3
    names = [p.name for p in case.probes]
    assert {"wall_pressure_1", "wall_pressure_4"} <= set(names)
    s1 = next(p for p in case.probes if p.name == "wall_pressure_1")
    assert len(s1.indices) == 2 and sum(s1.weights) == pytest.approx(1.0)
    with pytest.raises(jaxmps.ConfigError, match="unknown preset 'lobovski"):
        jaxmps.make_case("dam_break", preset="lobovski_h300")
    with pytest.raises(jaxmps.ConfigError, match="unknown preset"):
        jaxmps.make_case("hydrostatic", preset="lobovsky_h300")


def test_the_corrected_settings_apply_to_any_case_after_an_experiment_and_under_set_keys():
    """``SETTINGS`` presets hold for every case, combine with an experiment (left to right) and
    yield to explicit keys; a misspelt one is named with the closest preset."""
    case = jaxmps.make_case("solitary_wave", preset="corrected", dx=0.04)
    assert case.cfg.re_grad == 2.5 and case.cfg.grad_correction
    assert float(case.params.grad_correction) == 1.0 and float(case.params.p_art) == 10.0
    both = jaxmps.make_case("dam_break", preset="lobovsky_h300,corrected", dx=0.04, re_grad=2.1)
    assert both.settings["tank_width"] == 1.61 and both.cfg.re_grad == 2.1
    assert float(both.params.grad_correction) == 1.0
    assert jaxmps.make_case("dam_break", dx=0.04).cfg.re_grad == 2.1  # the study's, unchanged
    with pytest.raises(jaxmps.ConfigError, match="did you mean 'corrected'"):
        jaxmps.make_case("solitary_wave", preset="corected", dx=0.04)


def test_window_mean_traced_equals_numpy_under_jit_and_vmap():
    """The traced moving average (cumulative-sum differences) is the NumPy one (convolution),
    ends included, and runs batched: a vmapped XLA convolution of this size crashed the CPU
    backend, and calibration losses smooth every realisation's trace at once."""
    import jax
    import jax.numpy as jnp

    from jaxmps.analysis.signals import window_mean

    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, 50))
    for width in (2, 5, 20, 50, 80):
        got = jax.jit(jax.vmap(lambda y, w=width: window_mean(y, w)))(jnp.asarray(x))
        want = np.stack([window_mean(r, width) for r in x])
        np.testing.assert_allclose(np.asarray(got), want, rtol=1e-12, atol=1e-12)
    # a constant stays constant up to the ends, and the gradient is the transposed average
    np.testing.assert_allclose(np.asarray(window_mean(jnp.ones(9), 4)), 1.0)
    g = jax.grad(lambda y: window_mean(y, 3)[4])(jnp.zeros(9))
    np.testing.assert_allclose(np.asarray(g), [0, 0, 0, 1 / 3, 1 / 3, 1 / 3, 0, 0, 0])
