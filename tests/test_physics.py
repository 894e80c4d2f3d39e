"""Physics checks of the engine (BP unless named) at coarse resolution (numbers also reported by
``benchmarks/validation/validate_engine.py`` at the study's resolution)."""
import os

import numpy as np
import pytest

import jaxmps
from jaxmps import data
from jaxmps.core.state import Kind

REF = os.path.dirname(data.path("koshizuka_oka_1996_surge_mps"))  # the bundled reference data
RHO, G = 1000.0, 9.81


def _floor_reference(case):
    """rho g (H + l0/2): the floor probes (first wall layer, z = 0) sit half a spacing below the
    fluid's physical floor face, and the surface face is half a spacing above the top node H."""
    fluid = np.asarray(case.state.kind) == Kind.FLUID
    top = float(np.asarray(case.state.position)[fluid, 1].max())  # = H (top node)
    return RHO * G * (top + 0.5 * case.cfg.l0), RHO * G * top


def test_hydrostatic_bottom_pressure(hydro_case, hydro_run):
    """BP: the floor patch's time-averaged pressure after the first second near rho g (H + l0/2).

    BP at rest is noisy (the study's point): the patch mean's standard deviation in time is
    ~1.4 rho g H, and its 1-s mean is a chaotic sample. Over 16 runs from the lattice perturbed
    by 1e-12 m it read +0.5 ... +5.7 % (mean +1.6 %, sd 1.5 %) from rho g (H + l0/2); the single
    middle particle read -0.7 ... +11.5 %. So BP gets a bound of 8 % on the patch; the 2 %
    between rho g (H + l0/2) and rho g H is checked on IP1 (next test)."""
    t, p = hydro_run.probes["floor_pressure"]
    ref, _ = _floor_reference(hydro_case)
    late = t > 1.0
    mean = p[late].mean()
    assert abs(mean / ref - 1) < 0.08, (mean, ref)
    # the noise must stay bounded, and the pressure field must not drift: first and second
    # half of the window agree within the noise (measured: <= 2 % of the reference)
    assert p[late].std() < 3.0 * ref
    half = late & (t > 1.5)
    assert abs(p[half].mean() - mean) < 0.2 * ref


@pytest.fixture(scope="module")
def ip1_tank():
    case = jaxmps.make_case("hydrostatic", dx=0.02, model="ip1")
    return case, jaxmps.simulate(case, t_end=2.0, every=10**6)


def test_ip1_floor_pressure_is_hydrostatic_to_the_surface_face(ip1_tank):
    """IP1 (the study's coefficients) at rest: the floor patch's mean after 1 s within 1 % of
    rho g (H + l0/2), and so more than 1 % from rho g H (2 % lower). Measured over 6 runs from
    the lattice perturbed by 1e-12 m: -0.19 ... +0.12 %, a time fluctuation of 0.11-0.12 rho g H."""
    case, run = ip1_tank
    t, p = run.probes["floor_pressure"]
    ref, rho_g_h = _floor_reference(case)
    late = t > 1.0
    mean = p[late].mean()
    assert abs(mean / ref - 1) < 0.01, (mean, ref)
    assert abs(mean / rho_g_h - 1) > 0.01, (mean, rho_g_h)
    assert p[late].std() < 0.2 * ref
    assert int(run.state.status) == 0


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


def test_connected_fluid_probes_match_a_full_count(dam_case, dam_run):
    """The surface probes count neighbours only for their 16 highest candidates; that must give
    exactly the maximum over every particle counted: on the splashing dam break at its end, and
    on a state with 24 isolated spray particles above the column (more than the candidates,
    so the full count must take over), and also where no particle qualifies."""
    import jax
    import jax.numpy as jnp

    from jaxmps.cases import probes as pr
    from jaxmps.numerics import neighbors

    cfg = dam_case.cfg

    def reference(state, probe, band, values):
        ok = (state.active & (state.kind == Kind.FLUID) & band
              & (pr.fluid_neighbour_count(state, cfg) >= probe.min_neighbors))
        return float(jnp.max(jnp.where(ok, values, 0.0)))

    def check(state):
        x, z = state.position[:, 0], state.position[:, 1]
        got = {}
        for probe in dam_case.probes:
            if isinstance(probe, pr.ColumnHeight):
                ref = reference(state, probe, jnp.abs(x - probe.x_wall) < probe.band, z - probe.z_floor)
            elif isinstance(probe, pr.SurgeFront):
                ref = reference(state, probe, z < probe.z_floor + probe.band, x - probe.x_wall)
            else:
                continue
            got[probe.name] = float(jax.jit(lambda s, p=probe: p(s, cfg))(state))
            assert got[probe.name] == ref, (probe.name, got[probe.name], ref)
        assert set(got) == {"front", "column_height"}
        return got

    end = check(dam_run.state)
    assert end["front"] > 0.5  # a real, spread-out state
    # spray: 24 fluid particles lifted into the column probe's band above the water, each at
    # least 1.2 re from any other (no neighbours)
    s = dam_case.state
    fluid = np.nonzero(np.asarray(s.kind) == Kind.FLUID)[0][-24:]  # from the top of the column
    x = np.asarray(s.position).copy()
    x[fluid, 0] = np.where(np.arange(24) % 2, 0.01, 0.025)
    x[fluid, 1] = 1.0 + 1.2 * cfg.re_pnd * cfg.l0 * np.arange(24)
    sp = s.replace(position=jnp.asarray(x))
    nbr, status = neighbors.build(sp.position, sp.active, cfg, sp.status)
    assert int(status) == 0
    sp = sp.replace(nbr=nbr)
    spray = check(sp)
    assert spray["column_height"] < 0.8 + cfg.l0  # the spray is ignored, the column read
    # nothing qualifies: no fluid in the band at all
    empty = sp.replace(active=sp.active & (sp.kind != Kind.FLUID))
    assert check(empty) == {"front": 0.0, "column_height": 0.0}


def test_collision_model_exchanges_normal_momentum():
    """Collision model (method.md 2.7) on hand-built pairs: an approaching fluid pair closer than
    r_c leaves with -e times its normal approach speed and its total momentum kept, the tangential
    velocity untouched; a fluid particle against a wall (infinite mass) rebounds with -e times
    its normal speed; a separating pair is left alone."""
    import jax.numpy as jnp

    from jaxmps.core.state import NeighborList
    from jaxmps.numerics import operators as ops
    from jaxmps.solver.phases import collide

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
