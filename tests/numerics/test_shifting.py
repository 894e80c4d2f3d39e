"""Particle shifting (jaxmps.shifting): zero on the lattice, evens out a jittered one, moves the
velocity with the particle, leaves the free surface alone, and keeps a tank at rest."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import solver
from jaxmps.numerics import operators as ops
from jaxmps.numerics import shifting


def _geometry(case, x):
    s, cfg = case.state, case.cfg
    sc = solver.phases.start(s)
    fluid, member = sc.fluid, sc.member
    pairs = ops.make_pairs(x, s.nbr, s.active)
    w = ops.weight(pairs, cfg.re_pnd * cfg.l0)
    return pairs, w, fluid, ops.neighbour_mask(member, pairs)


def _interior(case, x, margin=3.5):
    """Fluid particles at least ``margin`` l0 from the walls and the free surface."""
    l0 = case.cfg.l0
    fluid = np.asarray(case.state.kind) == 0
    x = np.asarray(x)
    top, right = x[fluid, 1].max(), x[fluid, 0].max()
    return fluid & (x[:, 1] < top - margin * l0) & (x[:, 1] > margin * l0) & (
        x[:, 0] > margin * l0) & (x[:, 0] < right - margin * l0)


def test_no_shift_on_the_lattice_and_none_at_the_surface(hydro_case):
    cfg, s = hydro_case.cfg, hydro_case.state
    pairs, w, fluid, mj = _geometry(hydro_case, s.position)
    grad_c = np.asarray(shifting.concentration_gradient(pairs, w, cfg.n0_pnd))
    inner = _interior(hydro_case, s.position, margin=2.5)
    assert np.abs(grad_c[inner]).max() < 1e-9 / cfg.l0
    top = np.asarray(fluid) & np.isclose(np.asarray(s.position)[:, 1],
                                         np.asarray(s.position)[np.asarray(fluid), 1].max())
    # the top row's neighbourhood is one-sided: the gradient points down into the fluid, ~1/l0
    assert np.all(grad_c[top, 1] < -0.1 / cfg.l0)
    dr, du = shifting.shift(pairs, w, s.velocity, jnp.asarray(inner), mj, 0.05, cfg.l0,
                            cfg.n0_pnd, cfg.n0_grad, cfg.re_grad)
    assert np.all(np.asarray(dr)[~inner] == 0.0) and np.all(np.asarray(du)[~inner] == 0.0)


def test_shifting_evens_out_a_jittered_lattice(hydro_case):
    """Jitter 0.1 l0; 40 shifts of A = 0.05 bring the PND spread of the interior down by > 3x and
    never move a particle by more than the cap in one step."""
    cfg, s = hydro_case.cfg, hydro_case.state
    rng = np.random.default_rng(3)
    fluid = np.asarray(s.kind) == 0
    x0 = s.position + jnp.asarray(np.where(fluid[:, None], rng.normal(0, 0.1 * cfg.l0, s.position.shape), 0))
    inner = _interior(hydro_case, s.position)
    z = np.asarray(s.position)[:, 1]
    movable = jnp.asarray(fluid & (z < z[fluid].max() - 1.5 * cfg.l0))

    @jax.jit
    def once(x):
        pairs, w, _, mj = _geometry(hydro_case, x)
        dr, _ = shifting.shift(pairs, w, s.velocity, movable, mj, 0.05, cfg.l0, cfg.n0_pnd,
                               cfg.n0_grad, cfg.re_grad)
        return x + dr, ops.number_density(w, s.capacity), jnp.max(jnp.linalg.norm(dr, axis=1))

    x, n_first, step_max = once(x0)
    biggest = float(step_max)
    for _ in range(39):
        x, n_last, step_max = once(x)
        biggest = max(biggest, float(step_max))
    spread = lambda n: float(np.std(np.asarray(n)[inner]) / cfg.n0_pnd)
    assert spread(n_first) > 0.02
    assert spread(n_last) < spread(n_first) / 3, (spread(n_first), spread(n_last))
    assert 0.0 < biggest <= shifting.SHIFT_CAP * cfg.l0 * (1 + 1e-12)


def test_velocity_moves_with_the_particle(hydro_case):
    """u = G x (a linear field): the correction of a particle displaced from its lattice site is
    G dr, to the MPS gradient's accuracy on that slightly irregular neighbourhood (10 %)."""
    cfg, s = hydro_case.cfg, hydro_case.state
    x = np.asarray(s.position).copy()
    inner = _interior(hydro_case, x)
    i = int(np.nonzero(inner)[0][len(np.nonzero(inner)[0]) // 2])
    x[i] += np.array([0.08, -0.05]) * cfg.l0
    G = np.array([[0.3, -1.2], [0.7, 0.4]])  # 1/s
    u = jnp.asarray(x @ G.T)
    pairs, w, _, mj = _geometry(hydro_case, jnp.asarray(x))
    only = jnp.zeros(len(x), bool).at[i].set(True)
    dr, du = shifting.shift(pairs, w, u, only, mj, 0.5, cfg.l0, cfg.n0_pnd, cfg.n0_grad,
                            cfg.re_grad)
    dr, du = np.asarray(dr)[i], np.asarray(du)[i]
    # the shift sends the particle back towards its site
    assert np.dot(dr, [0.08, -0.05]) < 0
    np.testing.assert_allclose(du, G @ dr, rtol=0.1, atol=0.02 * np.abs(G @ dr).max())


@pytest.fixture(scope="module")
def shifted_tank():
    case = jaxmps.make_case("hydrostatic", dx=0.02, model="ip1", shift=0.2)
    return case, jaxmps.simulate(case, t_end=1.0, every=10**6)


def test_case_switch_and_tank_at_rest(shifted_tank, hydro_case):
    """IP1 with A = 0.2 in the 0.5 m tank at dx 0.02: the bottom pressure after 0.5 s has its
    mean within 3 % of rho g H and a fluctuation of 2.6 % (measured; 7.6 % without shifting, so
    the 5 % bound fails without it), the fluid stirs no more than without shifting (rms speed
    0.09 m/s either way, the MPS lattice's own jitter) and nothing leaves the tank."""
    case, run = shifted_tank
    assert case.cfg.shifting and not hydro_case.cfg.shifting
    assert float(case.params.shift) == 0.2 and float(hydro_case.params.shift) == 0.0
    t, p = run.probes["bottom_pressure"]
    rho_g_h = 1000.0 * 9.81 * case.settings["depth"]
    late = t > 0.5
    assert abs(np.mean(p[late]) / rho_g_h - 1.0) < 0.03
    assert np.std(p[late]) / rho_g_h < 0.05
    fluid = np.asarray(run.kind) == 0
    speed = np.linalg.norm(np.asarray(run.state.velocity)[fluid], axis=1)
    assert np.sqrt(np.mean(speed**2)) < 0.15, speed  # m/s
    assert np.all(np.asarray(run.state.active))  # nothing left the tank


def test_shift_on_a_case_built_without_it_is_an_error(hydro_case):
    """The phase is compiled in at build time: asking a case built with shift = 0 for shift > 0
    (simulate, ensemble, calibrate) is a ConfigError naming the fix, never a silent no-op."""
    from jaxmps.calibration import Trace, TraceLoss, calibrate
    from jaxmps.run.ensemble import ensemble, grid

    with pytest.raises(jaxmps.ConfigError, match="make_case"):
        jaxmps.simulate(hydro_case, t_end=0.01, params=hydro_case.params.replace(shift=0.2))
    batch, _ = grid(hydro_case.params, shift=[0.0, 0.1])
    with pytest.raises(jaxmps.ConfigError, match="shift > 0"):
        ensemble(hydro_case, batch, 5)
    ref = Trace(np.linspace(0.0, 0.01, 5), np.zeros(5))
    with pytest.raises(jaxmps.ConfigError, match="fitting shift"):
        calibrate(hydro_case, TraceLoss("bottom_pressure", ref), ("shift",), 5, progress=False)
