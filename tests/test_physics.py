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
