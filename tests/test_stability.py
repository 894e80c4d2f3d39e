"""Linear stability of the step (jaxmps.stability): the forward-mode Jacobian against finite
differences, and the leading mode of still water on the lattice (float64, the standing_wave tank
at rest, dx 0.02)."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import solver, stability
from jaxmps.state import Kind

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
    assert np.all(np.asarray(s.velocity)[fluid] == 0.0)
    after = jax.jit(lambda st: solver.step(st, case.params, case.cfg, case.model))(s)
    # one step from rest moves a fluid particle by ~1e-5 of a spacing (6e-7 m here), against
    # dt^2 g = 1e-5 m for a free fall: the pressure holds the settled fluid up
    moved = float(np.max(np.abs(np.asarray(after.position - s.position)[fluid])))
    assert moved < 1e-4 * case.cfg.l0


def test_step_jvp_matches_central_differences(tank):
    """J v from jax.jvp of one step equals (F(x + e v) - F(x - e v)) / 2e for a smooth
    perturbation of the fluid positions: the linearisation the power iteration uses is the
    step's own (relative difference well under 1e-4)."""
    case, s = tank
    fluid = jnp.asarray(np.asarray(case.state.kind) == Kind.FLUID)[:, None]
    x = s.position
    v = jnp.where(fluid, jnp.stack([jnp.sin(7.0 * x[:, 1]), jnp.cos(5.0 * x[:, 0])], axis=1), 0.0)

    @jax.jit
    def F(pos):
        return solver.step(s.replace(position=pos), case.params, case.cfg, case.model).position

    jv = jax.jit(lambda: jax.jvp(F, (x,), (v,))[1])()
    eps = 1e-7  # m: small enough to keep every switch (surface flag, p_hat's neighbour) in place
    fd = (F(x + eps * v) - F(x - eps * v)) / (2 * eps)
    jv, fd = np.asarray(jv)[np.asarray(fluid[:, 0])], np.asarray(fd)[np.asarray(fluid[:, 0])]
    assert np.linalg.norm(jv - fd) < 1e-4 * np.linalg.norm(jv)
    assert np.linalg.norm(jv) > 0.5 * np.linalg.norm(np.asarray(v)[np.asarray(fluid[:, 0])])


def test_still_water_lattice_buckles_rows_sliding(tank):
    """The leading mode of IP1 with the corrected gradient (the solitary-wave setting) on the
    lattice at rest: a growing mode (rate of order sqrt(g / l0), the still water's noise) in the
    bulk, rows of particles sliding horizontally against each other (benchmarks/README.md)."""
    case, s = tank
    mode = stability.leading_mode(case, s, n_iter=500)
    shape = stability.mode_shape(mode, case.cfg.l0)
    scale = np.sqrt(9.81 / case.cfg.l0)
    assert 0.3 * scale < mode["rate"] < 1.5 * scale
    assert np.std(mode["rates"][-100:]) < 0.1 * mode["rate"]  # converged
    assert shape["horizontal"] > 0.8 and shape["corr_x"] > 0.8 and shape["corr_z"] < -0.5
    assert shape["wall_columns"] < 0.2  # not a wall effect


def test_without_gravity_the_lattice_has_no_growing_mode(tank):
    """The control: with g = 0 the lattice at rest carries no pressure and no force, and the
    analysis finds no growing mode (it reads 0.0 /s here), where the same tank with gravity
    reads 16 /s."""
    case, _ = tank
    flat = jaxmps.make_case("standing_wave", **{**KEYS, "gz": 0.0})
    mode = stability.leading_mode(flat, stability.settle(flat, 1000.0, 0.1), n_iter=500)
    assert mode["fixed_point_residual"] == 0.0
    assert abs(mode["rate"]) < 0.25 * np.sqrt(9.81 / case.cfg.l0)


def test_settle_refuses_a_paddle_case():
    case = jaxmps.make_case("solitary_wave", dx=0.04, dtype=jnp.float64)
    with pytest.raises(jaxmps.ConfigError, match="moves walls"):
        stability.settle(case, 100.0, 0.1)
