"""Linear stability of the step (jaxmps.stability): the forward-mode Jacobian against finite
differences, and the leading mode of still water on the lattice (float64, the standing_wave tank
at rest, dx 0.02)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import solver
from jaxmps.analysis import stability
from jaxmps.core.state import Kind

KEYS = dict(dx=0.02, dt=1e-3, a=0.0, model="ip1", grad_correction=1.0, p_art=0.0, cg_tol=1e-12,
            cg_maxiter=2000, dtype=jnp.float64)


@pytest.fixture(scope="module")
def tank():
    """The tank settled at 1,000 /s of velocity damping (a fixed point of the step)."""
    case = jaxmps.make_case("standing_wave", **KEYS)
    return case, stability.settle(case, 1000.0, 0.5)


def test_settled_tank_is_a_fixed_point_at_rest(tank):
    case, s = tank
    fluid = np.asarray(case.state.kind) == Kind.FLUID
    after = jax.jit(lambda st: solver.step(st, case.params, case.cfg))(s)
    # one step from rest moves a fluid particle by 3e-5 of a spacing (6e-7 m here), against
    # dt^2 g = 1e-5 m for a free fall: the pressure holds the settled fluid up
    moved = float(np.max(np.abs(np.asarray(after.position - s.position)[fluid])))
    assert moved < 1e-4 * case.cfg.l0


def test_power_map_matches_central_differences(tank):
    """The map the power iteration applies, jax.jvp of the step in (x, u, n^k, n^{k-1}), against
    (F(s + e v) - F(s - e v)) / 2e for a smooth perturbation of the fluid positions and
    velocities, in all four outputs, the PND of the wall particles included (relative difference
    well under 1e-4 in each): the linearisation is the step's own."""
    case, s = tank
    f = np.asarray(case.state.kind) == Kind.FLUID
    fluid = jnp.asarray(f)[:, None]
    x = s.position
    dx = jnp.where(fluid, jnp.stack([jnp.sin(7.0 * x[:, 1]), jnp.cos(5.0 * x[:, 0])], axis=1), 0.0)
    du = jnp.where(fluid, jnp.stack([jnp.cos(3.0 * x[:, 1]), jnp.sin(4.0 * x[:, 0])], axis=1), 0.0)

    @jax.jit
    def F(pos, vel):
        t = solver.step(s.replace(position=pos, velocity=vel), case.params, case.cfg)
        return t.position, t.velocity, t.pnd, t.pnd_prev

    jv = jax.jit(lambda: jax.jvp(F, (x, s.velocity), (dx, du))[1])()
    eps = 1e-7  # m and m/s: small enough to keep every switch (surface flag, p_hat's neighbour)
    plus, minus = F(x + eps * dx, s.velocity + eps * du), F(x - eps * dx, s.velocity - eps * du)
    for name, a, p, m in zip(("position", "velocity", "pnd", "pnd_prev"), jv, plus, minus):
        fd = (np.asarray(p) - np.asarray(m)) / (2 * eps)
        a = np.asarray(a)
        assert np.linalg.norm(a - fd) <= 1e-4 * np.linalg.norm(a) + 1e-12, name
    wall = np.asarray(case.state.kind) == Kind.WALL
    assert np.linalg.norm(np.asarray(jv[2])[wall]) > 0  # the walls' PND follows the fluid


@pytest.fixture(scope="module")
def rows_mode(tank):
    case, s = tank
    return stability.leading_mode(case, s, n_iter=500)


def test_still_water_lattice_buckles_rows_sliding(tank, rows_mode):
    """The leading mode of IP1 with the corrected gradient (the solitary-wave setting) on the
    lattice at rest: a growing mode (rate of order sqrt(g / l0), the still water's noise) away
    from the walls, rows of particles sliding horizontally against each other
    (benchmarks/README.md)."""
    case, _ = tank
    mode = rows_mode
    shape = stability.mode_shape(mode, case.cfg.l0)
    scale = np.sqrt(9.81 / case.cfg.l0)
    assert 0.3 * scale < mode["rate"] < 1.5 * scale
    assert np.std(mode["rates"][-100:]) < 0.1 * mode["rate"]  # converged
    assert shape["horizontal"] > 0.8 and shape["corr_x"] > 0.8 and shape["corr_z"] < -0.5
    # the four wall columns hold 20 % of the fluid at dx 0.02: a uniform mode would read 0.2
    assert shape["wall_columns"] < 0.08


def test_pencil_estimate_of_the_buckling(tank, rows_mode):
    """stability.rows_sliding_estimate, the one-body repulsion as central pair forces on the
    infinite square lattice, against the step's own leading mode. It neglects the tank's depth,
    so it bounds the measured rate from above: 16.3 against 20.7 /s here (ten rows deep), 28.0
    against 29.3 /s at dx 0.01 and 16.5 against 18.1 /s with re_grad 2.5
    (benchmarks/studies/lattice_stability.py). Its scalings follow the derivation: sqrt(g / l0) and
    sqrt(theta); with re_grad 1.5 the only pairs an odd number of rows apart are the vertical
    and diagonal ones, and the diagonals' stiffness wins (no rows-sliding mode)."""
    case, _ = tank
    est = stability.rows_sliding_estimate(case.cfg.re_grad, case.cfg.l0)
    assert est["n0"] == pytest.approx(case.cfg.n0_grad, rel=1e-12)
    assert 0.6 * est["rate"] < rows_mode["rate"] < 1.05 * est["rate"]
    half = stability.rows_sliding_estimate(case.cfg.re_grad, case.cfg.l0 / 2, theta=0.5)
    assert half["rate"] == pytest.approx(est["rate"], rel=1e-12)  # 2 / l0 times 1/2
    assert stability.rows_sliding_estimate(1.5, case.cfg.l0)["stiffness"] > 0
    assert stability.rows_sliding_estimate(2.5, case.cfg.l0)["rate"] < est["rate"]


def test_growth_rate_falls_with_gravity(tank, rows_mode):
    """The mode is gravity's: the same tank at g/4 (traced, the same executables) grows more
    slowly, but still grows. Measured: 4.3 against 16.3 /s here (ten rows deep), 13.3 against
    27.9 /s at dx 0.01 (0.48, close to sqrt(1/4); benchmarks/studies/lattice_stability.py)."""
    case, _ = tank
    quarter = jaxmps.make_case("standing_wave", **{**KEYS, "gz": -9.81 / 4})
    mode = stability.leading_mode(quarter, stability.settle(quarter, 1000.0, 0.5), n_iter=500)
    assert 0.1 < mode["rate"] / rows_mode["rate"] < 0.7


def test_hex_lattice_has_no_bulk_mode(rows_mode):
    """The same tank on the hex lattice (``lattice='hex'``): under the p-hat gradient's one-body
    repulsion a square lattice buckles into sliding rows, a hexagonal one does not. With IP2 and
    the corrected gradient its leading mode grows at 0.9 /s here (1.5 /s at dx 0.01), against
    16-18 /s for the square lattice (benchmarks/README.md)."""
    case = jaxmps.make_case("standing_wave", **{**KEYS, "model": "ip2", "lattice": "hex"})
    assert case.cfg.lattice == "hex"
    mode = stability.leading_mode(case, stability.settle(case, 1000.0, 0.5), n_iter=500)
    assert mode["rate"] < 0.15 * rows_mode["rate"]


def test_short_hat_kernel_has_no_rows_sliding_mode(rows_mode):
    """The one-body repulsion on a kernel of 1.5 l0 (``re_hat``; the pressure differences keep
    re_grad 2.1): the pencil estimate's stiffness turns positive below 1.547 l0, and the step's
    own leading mode of the square tank no longer grows as the rows-sliding one does: 0.7 against
    16.3 /s here, 1.8 against 29.4 /s at dx 0.01 with P_a = 10 Pa (benchmarks/README.md)."""
    case = jaxmps.make_case("standing_wave", **{**KEYS, "re_hat": 1.5})
    assert case.cfg.hat_kernel == 1.5 and case.cfg.re_grad == 2.1
    assert stability.rows_sliding_estimate(1.5, case.cfg.l0)["stiffness"] > 0
    assert stability.rows_sliding_estimate(1.6, case.cfg.l0)["stiffness"] < 0
    mode = stability.leading_mode(case, stability.settle(case, 1000.0, 0.5), n_iter=500)
    assert mode["rate"] < 0.3 * rows_mode["rate"]


def test_settle_refuses_a_paddle_case():
    case = jaxmps.make_case("solitary_wave", dx=0.04, dtype=jnp.float64)
    with pytest.raises(jaxmps.ConfigError, match="moves walls"):
        stability.settle(case, 100.0, 0.1)


def test_leading_mode_refuses_a_failing_step(tank):
    """A state whose step sets a status bit (here a NaN velocity: NONFINITE) has no Jacobian to
    linearise: a clear error, not a rate."""
    case, s = tank
    fluid = int(np.nonzero(np.asarray(case.state.kind) == Kind.FLUID)[0][0])
    bad = s.replace(velocity=s.velocity.at[fluid, 0].set(jnp.nan))
    with pytest.raises(jaxmps.ConfigError, match="the step at the given state fails: .*NaN or Inf"):
        stability.leading_mode(case, bad, n_iter=2)
