"""The matrix-free PPE equals its assembled matrix, which is symmetric positive definite, and
the CG solve reports iterations, residual and non-convergence."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmps import ppe, solver
from jaxmps import operators as ops
from jaxmps.pressure_models import StepContext


@pytest.fixture(scope="module")
def system(hydro_case):
    """The PPE of the hydrostatic tank (dx = 0.02) at its initial state."""
    case = hydro_case
    s, cfg, prm = case.state, case.cfg, case.params
    fluid, member = solver._masks(s)
    pairs = ops.make_pairs(s.position, s.nbr, s.active)
    w_lap = ops.weight(pairs, cfg.re_lap * cfg.l0, member)
    w_pnd = ops.weight(pairs, cfg.re_pnd * cfg.l0, s.active)
    n = ops.number_density(w_pnd)
    ctx = StepContext(cfg, prm, s.pnd, s.pnd_prev, pairs, w_pnd, None, w_lap, n, s.velocity, member)
    inner = member & ~case.model.surface(ctx)
    # a source with structure: compress the bottom
    rhs = jnp.where(inner, 1.0 + 0.1 * s.position[:, 1], 0.0)
    a_lap = 2 * cfg.dim / (cfg.lam * cfg.n0_lap)
    return ppe.assemble_system(pairs.idx, w_lap, inner, member, rhs, prm.rho, prm.alpha, prm.dt,
                               a_lap), inner


def test_matrix_free_equals_assembled(system):
    sys_, _ = system
    a = ppe.dense_matrix(sys_)
    v = np.random.default_rng(1).standard_normal(a.shape[0])
    np.testing.assert_allclose(np.asarray(sys_.matvec(jnp.asarray(v))), a @ v, rtol=1e-12,
                               atol=1e-12 * np.abs(a).max())


def test_assembled_matrix_is_spd(system):
    sys_, inner = system
    a = ppe.dense_matrix(sys_)
    np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12 * np.abs(a).max())
    ev = np.linalg.eigvalsh(a)
    assert ev.min() > 0
    assert int(np.sum(inner)) > 100  # a real system, not only identity rows


def test_cg_solves_to_tolerance_and_reports(system):
    sys_, inner = system
    a = ppe.dense_matrix(sys_)
    p, iters, res = jax.jit(lambda s: ppe.solve(s, jnp.zeros_like(s.rhs), 1e-10, 2000))(sys_)
    exact = np.linalg.solve(a, np.asarray(sys_.rhs))
    np.testing.assert_allclose(np.asarray(p), exact, rtol=1e-7, atol=1e-9 * np.abs(exact).max())
    assert 1 < int(iters) < 2000
    assert float(res) <= 1e-10 * 1.01
    # a warm start from the solution needs (almost) no iterations
    _, it2, _ = ppe.solve(sys_, jnp.asarray(exact), 1e-10, 2000)
    assert int(it2) <= 2


def test_cg_non_convergence_is_visible(system):
    sys_, _ = system
    _, iters, res = ppe.solve(sys_, jnp.zeros_like(sys_.rhs), 1e-12, 3)
    assert int(iters) == 3 and float(res) > 1e-6
