"""Physics checks of the BP engine at coarse resolution (numbers also reported by
``benchmarks/validate_engine.py`` at the study's resolution)."""
import os

import numpy as np
import pytest

from jaxmps.state import Kind

REF = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "reference")
RHO, G = 1000.0, 9.81


def test_hydrostatic_bottom_pressure(hydro_case, hydro_run):
    """Time-averaged bottom pressure after the first second against rho g (H + l0/2): the probe
    (first floor wall layer) sits half a spacing below the fluid's physical floor face."""
    t, p = hydro_run.probes["bottom_pressure"]
    l0 = hydro_case.cfg.l0
    fluid = np.asarray(hydro_case.state.kind) == Kind.FLUID
    top = float(np.asarray(hydro_case.state.position)[fluid, 1].max())  # = H (top node)
    ref = RHO * G * (top + 0.5 * l0)  # surface face at H + l0/2, probe at z = 0
    late = t > 1.0
    mean = p[late].mean()
    assert abs(mean / ref - 1) < 0.03, (mean, ref)
    # BP at rest is noisy (the study's point); the noise must stay bounded, and the pressure
    # field must not drift: first and second half of the window agree within the noise.
    assert p[late].std() < 3.0 * ref
    half = late & (t > 1.5)
    assert abs(p[half].mean() - mean) < 0.2 * ref


def test_hydrostatic_water_stays_in_place(hydro_case, hydro_run):
    """BP at rest jitters (particles near the surface hop, as the study reports), but the water
    must neither drift, compress nor expand: centre of mass within 0.5 l0, the 95th-percentile
    height within 1 l0 of the initial one."""
    s = hydro_run.state
    fluid = np.asarray(s.kind) == Kind.FLUID
    x0 = np.asarray(hydro_case.state.position)[fluid]
    x1 = np.asarray(s.position)[fluid]
    l0 = hydro_case.cfg.l0
    assert np.all(np.abs(x1.mean(0) - x0.mean(0)) < 0.5 * l0)
    assert abs(np.percentile(x1[:, 1], 95) - np.percentile(x0[:, 1], 95)) < l0
    assert int(s.status) == 0


def test_dam_break_conserves_particles_and_stays_in_tank(dam_case, dam_run):
    s = dam_run.state
    kind = np.asarray(s.kind)
    assert np.all(np.asarray(s.active))
    assert np.array_equal(kind, np.asarray(dam_case.state.kind))
    x = np.asarray(s.position)[kind == Kind.FLUID]
    l0 = dam_case.cfg.l0
    assert x[:, 0].min() > 0.0 and x[:, 0].max() < 1.0  # inside the wall lines
    assert x[:, 1].min() > 0.0
    # walls never move
    w = kind != Kind.FLUID
    np.testing.assert_array_equal(np.asarray(s.position)[w], np.asarray(dam_case.state.position)[w])
    assert dam_run.summary["status"] == 0


def _ko_reference():
    lines = [l for l in open(os.path.join(REF, "koshizuka_oka_1996_surge_mps.csv"))
             if not l.startswith("#")]
    return np.loadtxt(lines[1:], delimiter=",")


def test_dam_break_surge_front_against_koshizuka_oka(dam_case, dam_run):
    """Front position against the original MPS paper's computed surge (T = t sqrt(2g/L),
    Z = z/L, L = column width): times to reach each reference Z agree within 8 %
    (mean), and the front reaches the far wall."""
    ref = _ko_reference()
    t, f = dam_run.probes["front"]
    L = 0.4
    T = t * np.sqrt(2 * G / L)
    Z = np.maximum.accumulate(f / L)
    assert np.all(np.diff(f[t < 0.25]) > -dam_case.cfg.l0)  # the front advances
    usable = (ref[:, 1] > 1.1) & (ref[:, 1] < (1.0 - 1.5 * dam_case.cfg.l0) / L)
    T_sim = np.interp(ref[usable, 1], Z, T)
    rel = np.abs(T_sim - ref[usable, 0]) / ref[usable, 0]
    assert rel.mean() < 0.08, rel
    assert f.max() >= 1.0 - 1.5 * dam_case.cfg.l0


def test_dam_break_wall_pressure_after_impact(dam_run):
    """No pressure on the far wall before the surge arrives; a positive load after impact."""
    t, p = dam_run.probes["wall_pressure"]
    assert np.all(p[t < 0.2] == 0.0)
    assert p[(t > 0.3) & (t < 0.5)].mean() > 0.1 * RHO * G * 0.1


def test_column_height_falls(dam_run):
    t, h = dam_run.probes["column_height"]
    assert h[0] == pytest.approx(0.8, abs=0.021)
    assert h[-1] < 0.5


def test_collision_model_exchanges_normal_momentum():
    """Collision model (method.md 2.7) on hand-built pairs: an approaching fluid pair closer than
    r_c leaves with -e times its normal approach speed and its total momentum kept, the tangential
    velocity untouched; a fluid particle against a wall (infinite mass) rebounds with -e times
    its normal speed; a separating pair is left alone."""
    import jax.numpy as jnp

    from jaxmps import operators as ops
    from jaxmps.solver import collide
    from jaxmps.state import NeighborList

    l0, e = 0.01, 0.2
    x = jnp.array([[0.0, 0.0], [0.6 * l0, 0.0],  # fluid pair, approaching
                   [1.0, 0.0], [1.0 + 0.6 * l0, 0.0],  # fluid + wall
                   [2.0, 0.0], [2.0 + 0.6 * l0, 0.0]], dtype=jnp.float64)  # separating
    u = jnp.array([[1.0, 0.3], [-0.5, 0.0], [2.0, 0.0], [0.0, 0.0], [-1.0, 0.0], [1.0, 0.0]])
    n = 6
    idx = jnp.array([[1, n], [0, n], [3, n], [2, n], [5, n], [4, n]], jnp.int32)
    nbr = NeighborList(idx=idx, ref_position=x, count=jnp.full(n, 1, jnp.int32))
    active = jnp.ones(n, bool)
    fluid = jnp.array([True, True, True, False, True, True])
    pairs = ops.make_pairs(x, nbr, active)
    is_fluid_j = ops.gather(fluid, idx, False)
    dt = 1e-4
    u2, x2 = collide(pairs, u, x, fluid, is_fluid_j, 0.7 * l0, e, dt)
    u, u2 = np.asarray(u), np.asarray(u2)
    # pair 0-1: normal relative speed 1.5 -> -0.3, momentum and tangential speed kept
    assert np.isclose(u2[1, 0] - u2[0, 0], -e * (u[1, 0] - u[0, 0]), rtol=1e-12)
    np.testing.assert_allclose(u2[0] + u2[1], u[0] + u[1], rtol=1e-12)
    assert u2[0, 1] == u[0, 1]
    # fluid 2 against the wall 3: 2 m/s -> -0.4 m/s; the wall does not move
    assert np.isclose(u2[2, 0], -e * u[2, 0], rtol=1e-12)
    np.testing.assert_array_equal(u2[3], u[3])
    # separating pair: untouched, positions moved by dt du only where du != 0
    np.testing.assert_array_equal(u2[4:], u[4:])
    np.testing.assert_allclose(np.asarray(x2), np.asarray(x) + dt * (u2 - u), rtol=0, atol=1e-15)
