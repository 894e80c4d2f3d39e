"""The matrix-free PPE equals its assembled matrix, which is symmetric positive definite, and
the CG solve reports iterations, residual and non-convergence."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics_setup import assembled, initial_ppe

from jaxmps import solver
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError
from jaxmps.numerics import ppe


@pytest.fixture(scope="module")
def system(hydro_case):
    """The PPE of the hydrostatic tank (dx = 0.02) at its initial state."""
    cfg, s = hydro_case.cfg, hydro_case.state
    system, inner = initial_ppe(hydro_case)
    # the system lives on the table's rows: the trailing dummies have none and are no unknowns
    assert system.diag.shape == (cfg.rows,) and cfg.rows < s.capacity
    assert not np.any(np.asarray(inner)[cfg.rows:])
    return system, system.inner


def test_matrix_free_equals_assembled(system):
    sys_, _ = system
    assembled(sys_)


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


def test_adjoint_solve_survives_cotangents_beyond_the_square_root_of_the_float_range(system):
    """Through a chaotic rollout the cotangents reaching a PPE solve grow exponentially; CG's
    inner products square them. The adjoint solve scales its right-hand side by a power of two:
    a cotangent of 1e200 gives exactly 1e200 (to rounding) times the adjoint of a unit one,
    where the unscaled CG overflowed to NaN (|b|^2 = 1e400)."""
    sys_, _ = system
    zero = jnp.zeros_like(sys_.rhs)
    _, vjp = jax.vjp(lambda b: ppe.solve(dataclasses.replace(sys_, rhs=b), zero, 1e-10, 2000)[0],
                     sys_.rhs)
    ct = jnp.asarray(np.random.default_rng(2).standard_normal(sys_.rhs.shape))
    (unit,) = vjp(ct)
    (big,) = vjp(1e200 * ct)
    assert np.all(np.isfinite(np.asarray(big)))
    np.testing.assert_allclose(np.asarray(big) / 1e200, np.asarray(unit), rtol=1e-9,
                               atol=1e-12 * float(np.abs(np.asarray(unit)).max()))
    # and the adjoint is A^-1 ct (A symmetric)
    exact = np.linalg.solve(ppe.dense_matrix(sys_), np.asarray(ct))
    np.testing.assert_allclose(np.asarray(unit), exact, rtol=1e-6, atol=1e-8 * np.abs(exact).max())


def test_cg_non_convergence_is_visible(system):
    sys_, _ = system
    _, iters, res = ppe.solve(sys_, jnp.zeros_like(sys_.rhs), 1e-12, 3)
    assert int(iters) == 3 and float(res) > 1e-6


def test_packed_system_is_the_same_matrix(system):
    """compact() keeps exactly the nonzero off-diagonal entries in fewer columns, and says when
    a row does not fit."""
    sys_, _ = system
    width = int(np.max(np.sum(np.asarray(sys_.offdiag) != 0, axis=1)))
    packed, over = ppe.compact(sys_, width)
    assert packed.idx.shape[1] == width < sys_.idx.shape[1] and not bool(over)
    np.testing.assert_array_equal(ppe.dense_matrix(packed), ppe.dense_matrix(sys_))
    _, over = ppe.compact(sys_, width - 1)
    assert bool(over)
    # the gradient of a matvec through the packed coefficients equals the unpacked one
    v = jnp.asarray(np.random.default_rng(2).standard_normal(sys_.diag.shape[0]))
    g = jax.grad(lambda o: jnp.sum(ppe.compact(sys_.__class__(
        sys_.idx, o, sys_.diag, sys_.inner, sys_.rhs), width)[0].matvec(v) ** 2))(sys_.offdiag)
    g_ref = jax.grad(lambda o: jnp.sum(sys_.__class__(
        sys_.idx, o, sys_.diag, sys_.inner, sys_.rhs).matvec(v) ** 2))(sys_.offdiag)
    nz = np.asarray(sys_.offdiag) != 0  # (zero entries are masked pairs: no gradient there)
    np.testing.assert_allclose(np.asarray(g)[nz], np.asarray(g_ref)[nz], rtol=1e-12, atol=0)
    assert np.all(np.asarray(g)[~nz] == 0)


def test_packed_and_unpacked_steps_agree(hydro_case):
    """ppe_pack (on by default only above 10,000 particles) changes the cost, not the result: 30
    hydrostatic steps with the PPE packed and unpacked agree to rounding, with the same CG
    iterations; the packed run is what every larger case takes."""
    import jaxmps

    packed = jaxmps.make_case("hydrostatic", dx=0.02, preset="study", ppe_pack=True)
    assert not hydro_case.cfg.ppe_pack and packed.cfg.ppe_pack
    assert hydro_case.settings["ppe_pack"] is False
    out = []
    for case in (hydro_case, packed):
        run = jax.jit(lambda s, p, c=case: solver.scan_steps(s, p, c.cfg, (), 30))
        s, diag = run(case.state, case.params)
        assert int(s.status) == 0
        out.append((np.asarray(s.position), np.asarray(s.pressure), np.asarray(diag["cg_iterations"])))
    np.testing.assert_allclose(out[1][0], out[0][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[1][1], out[0][1], rtol=1e-9, atol=1e-6)
    np.testing.assert_array_equal(out[1][2], out[0][2])


@pytest.mark.parametrize("additive", [False, True])
def test_two_level_preconditioner_solves_with_fewer_iterations(system, hydro_case, additive):
    """The aggregation preconditioner (performance.md) gives the same solution as Jacobi-PCG
    in fewer iterations; aggregates number the occupied cells 0..n-1 with no gaps."""
    sys_, inner = system
    cfg = hydro_case.cfg
    x = hydro_case.state.position[:hydro_case.cfg.rows]  # the system's rows
    cap = 128
    agg, n_occ = ppe.aggregates(x, inner, 4 * cfg.l0, cfg.domain_lo, cfg.coarse_shape, cap)
    agg_in = np.asarray(agg)[np.asarray(inner)]
    assert 0 < int(n_occ) <= cap
    np.testing.assert_array_equal(np.unique(agg_in), np.arange(int(n_occ)))
    assert np.all(np.asarray(agg)[~np.asarray(inner)] == cap)
    zero = jnp.zeros_like(sys_.rhs)
    p_j, it_j, _ = ppe.solve(sys_, zero, 1e-10, 2000)
    inverse = ppe.coarse_inverse(sys_, agg, cap)
    # the explicit inverse is the inverse of P^T A P, assembled here densely from A
    a = ppe.dense_matrix(sys_)
    prol = np.zeros((a.shape[0], cap + 1))
    prol[np.arange(a.shape[0]), np.asarray(agg)] = 1.0
    m = int(n_occ)
    ac = (prol.T @ a @ prol)[:m, :m]
    np.testing.assert_allclose(np.asarray(inverse)[:m, :m] @ ac, np.eye(m), atol=1e-9)
    pc = ppe.multilevel(sys_, agg, (), inverse, additive=additive)
    p_t, it_t, res_t = ppe.solve(sys_, zero, 1e-10, 2000, pc)
    assert float(res_t) <= 1e-10 * 1.01
    np.testing.assert_allclose(np.asarray(p_t), np.asarray(p_j), rtol=1e-6,
                               atol=1e-8 * float(jnp.max(jnp.abs(p_j))))
    assert int(it_t) < 0.6 * int(it_j)


def test_a_kept_coarse_level_only_weakens_the_preconditioner(system, hydro_case):
    """A coarse level kept from an earlier step (rows since turned unknowns or not, particles
    since moved, another matrix) still preconditions CG to the same solution and tolerance,
    nearly as well as a fresh one; :func:`ppe.refresh` rebuilds it after ``coarse_refresh``
    solves, or sooner when too many unknowns have no aggregate."""
    sys_, inner = system
    cfg = hydro_case.cfg.replace(coarse_refresh=3)
    x = hydro_case.state.position[:hydro_case.cfg.rows]  # the system's rows
    cap = cfg.coarse_capacity
    # "an earlier step": a third of the top inner row was then surface, a few free-surface rows
    # were inner, the particles were 3 mm lower and the matrix 10 % stiffer
    z, dx, ids = np.asarray(x[:, 1]), cfg.l0, np.arange(len(x))
    ins, fluid = np.asarray(inner), np.asarray(hydro_case.state.kind)[:len(x)] == Kind.FLUID
    top = float(np.max(z[ins & fluid]))
    top_row = ins & fluid & (z > top - 0.5 * dx)
    above = ~ins & fluid & (np.abs(z - top - dx) < 0.5 * dx)
    then = (ins & ~(top_row & (ids % 3 == 0))) | (above & (ids % 5 == 0))
    assert 0 < np.sum(ins & ~then) <= ppe.STALE_FRACTION * np.sum(ins)
    earlier = dataclasses.replace(sys_, inner=jnp.asarray(then), diag=1.1 * sys_.diag,
                                  offdiag=1.1 * sys_.offdiag)
    blank = ppe.stale_coarse_level(len(x), cap)
    assert int(blank.age) >= cfg.coarse_refresh
    old, _ = ppe.refresh(blank, earlier, x - jnp.array([0.0, 0.003]), cfg)
    assert int(old.age) == 1
    level, agg = ppe.refresh(old, sys_, x, cfg)  # kept: the old aggregates and inverse
    assert int(level.age) == 2 and np.array_equal(level.inverse, old.inverse)
    assert np.all(np.asarray(agg)[~np.asarray(inner)] == cap)
    assert np.array_equal(np.asarray(agg)[then & np.asarray(inner)],
                          np.asarray(old.agg)[then & np.asarray(inner)])
    zero = jnp.zeros_like(sys_.rhs)
    p_j, it_j, _ = ppe.solve(sys_, zero, 1e-10, 2000)
    fresh, agg_f = ppe.refresh(blank, sys_, x, cfg)
    _, it_f, _ = ppe.solve(sys_, zero, 1e-10, 2000,
                           ppe.multilevel(sys_, agg_f, (), fresh.inverse, additive=True))
    p_o, it_o, res_o = ppe.solve(sys_, zero, 1e-10, 2000,
                                 ppe.multilevel(sys_, agg, (), level.inverse, additive=True))
    assert float(res_o) <= 1e-10 * 1.01
    np.testing.assert_allclose(np.asarray(p_o), np.asarray(p_j), rtol=1e-6,
                               atol=1e-8 * float(jnp.max(jnp.abs(p_j))))
    assert int(it_f) <= int(it_o) <= 1.2 * int(it_f) < 0.7 * int(it_j)
    # ages: used at ages 1 and 2, rebuilt at the third solve after the build
    level, _ = ppe.refresh(level, sys_, x, cfg)
    assert int(level.age) == 3 and np.array_equal(level.inverse, old.inverse)
    level, _ = ppe.refresh(level, sys_, x, cfg)
    assert int(level.age) == 1
    np.testing.assert_allclose(np.asarray(level.inverse), np.asarray(fresh.inverse), rtol=1e-12)
    # rebuilt early when more of today's unknowns lie outside its aggregates: the whole top row
    # was surface then
    then = ins & ~top_row
    assert np.sum(ins & ~then) > ppe.STALE_FRACTION * np.sum(ins)
    old, _ = ppe.refresh(blank, dataclasses.replace(earlier, inner=jnp.asarray(then)), x, cfg)
    level, agg = ppe.refresh(old, sys_, x, cfg)
    assert int(level.age) == 1 and np.array_equal(np.asarray(agg), np.asarray(agg_f))


def test_coarse_level_is_sized_from_the_layout_and_bounded():
    """Auto aggregates: 4 l0 with room for 1.1x the initial occupied cells, grown where the
    dense coarse problem would exceed 512 unknowns (up to 1,280 for the largest systems), kept
    for 2 aggregate sides' worth of steps (at least 8); above MULTIGRID_ABOVE aggregates of 4 l0
    the multigrid instead; an explicit size is kept."""
    import jaxmps
    from jaxmps.cases import registry as cases
    from jaxmps.cases.registry import check, coarse_unknowns_max

    c = jaxmps.make_case("dam_break", dx=0.02)
    assert c.cfg.preconditioner == "additive" and c.cfg.coarse_cell == 4.0
    assert 32 <= c.cfg.coarse_capacity <= 512 and c.cfg.coarse_capacity % 16 == 0
    assert c.cfg.coarse_refresh == 8
    assert c.cfg.coarse_levels == ()  # small enough to invert densely
    fine = jaxmps.make_case("dam_break", dx=0.005, coarse_solve="dense")
    assert fine.cfg.coarse_cell > 4.0 and fine.cfg.coarse_capacity <= 512
    assert fine.cfg.coarse_refresh == round(2 * fine.cfg.coarse_cell) > 8
    # auto: more 4 l0 aggregates than MULTIGRID_ABOVE are solved by multigrid, down to a grid
    # of at most 512 cells, each grid smaller than the one before (the geometry alone: 56,028
    # particles at dx 0.0025); fewer stay dense
    assert fine.cfg == jaxmps.make_case("dam_break", dx=0.005).cfg
    spec = cases.case_spec("dam_break")
    s = check({**spec.defaults, "dx": 0.0025}, cases.case_keys("dam_break"), "dam_break")
    level = cases.coarse_level_settings(spec.build(s), 0.0025, s)
    caps = (level["coarse_capacity"],) + level["coarse_levels"]
    assert level["coarse_cell"] == 4.0 and caps[0] > cases.MULTIGRID_ABOVE and caps[-1] <= 512
    assert len(caps) >= 3 and all(a > b for a, b in zip(caps, caps[1:]))
    assert level["coarse_refresh"] == 8
    with pytest.raises(ConfigError, match="coarse_cell >= re_lap"):
        jaxmps.make_case("dam_break", dx=0.02, coarse_solve="multigrid", coarse_cell=3.0)
    assert [coarse_unknowns_max(n) for n in (4_428, 92_160, 214_428, 10**7)] == [512, 512, 1191, 1280]
    fixed = jaxmps.make_case("dam_break", dx=0.02, coarse_cell=3.0, coarse_capacity=64,
                             coarse_refresh=3)
    assert (fixed.cfg.coarse_cell, fixed.cfg.coarse_capacity, fixed.cfg.coarse_refresh) == (3.0, 64, 3)
    with pytest.raises(ConfigError, match="coarse_cell"):  # 1e-300 overflowed the cell index
        jaxmps.make_case("dam_break", dx=0.04, coarse_cell=1e-300)


def test_blas_threads_limited_at_import():
    """jaxmps sets scipy's OpenBLAS (jax's CPU LAPACK) to one thread: threaded, it competes
    with XLA's pool for the cores (runtime.py)."""
    import jaxmps  # noqa: F401
    from jaxmps.core.runtime import blas_threads

    threads = blas_threads()
    if not threads:
        pytest.skip("scipy's OpenBLAS is not a separate library here")
    assert set(threads.values()) == {1}, threads


def test_a_coarse_level_that_does_not_fit_the_configuration_is_refused(hydro_case):
    """A state whose kept coarse level was built for another coarse capacity is refused when the
    step is traced, naming the fix; a state without one (made by hand) gets a fresh level."""
    case = hydro_case
    cfg = case.cfg.replace(coarse_capacity=case.cfg.coarse_capacity + 16)
    with pytest.raises(ConfigError, match="coarse level has .* unknowns.*coarse=None"):
        jax.eval_shape(lambda s: solver.step(s, case.params, cfg), case.state)
    out = jax.eval_shape(lambda s: solver.step(s, case.params, cfg),
                         case.state.replace(coarse=None))
    assert out.coarse is None and out.pressure.shape == case.state.pressure.shape


@pytest.fixture(scope="module")
def grids(system, hydro_case):
    """A three-grid hierarchy of the tank's PPE on 3.2 l0 cells (the narrowest a 3 x 3 pattern
    allows at re_lap = 3.1), with capacities that hold every occupied cell."""
    sys_, inner = system
    cfg = hydro_case.cfg
    x = hydro_case.state.position[:cfg.rows]
    cell = 3.2 * cfg.l0
    shape = tuple(int(np.ceil((h - l) / cell)) + 1 for l, h in zip(cfg.domain_lo, cfg.domain_hi))
    c = np.floor((np.asarray(x)[np.asarray(inner)] - np.asarray(cfg.domain_lo)) / cell).astype(int)
    caps = []
    for _ in range(3):
        caps.append(len(np.unique(c[:, 0] * 10**6 + c[:, 1])))
        c = c // 2
    assert caps[0] > caps[1] > caps[2] > 1
    agg, levels, inverse = ppe.grid_hierarchy(sys_, x, cell, cfg.domain_lo, shape, tuple(caps))
    uncovered = np.sum(np.asarray(inner) & (np.asarray(agg) >= caps[0]))
    assert int(uncovered) == 0 and len(levels) == 2
    return agg, levels, inverse, caps


def _prolongation(index, n_coarse):
    """Dense piecewise-constant P: (fine, coarse), 1 where a fine unknown lies in a cell."""
    index = np.asarray(index)
    p = np.zeros((len(index), n_coarse))
    ok = index < n_coarse
    p[np.arange(len(index))[ok], index[ok]] = 1.0
    return p


def test_grid_levels_are_galerkin_products(system, grids):
    """Every grid's 3 x 3 pattern is exactly P^T A P of the level before (the cells are at
    least the Laplacian radius wide, so no coupling is lost), and the coarsest inverse inverts
    its product."""
    sys_, _ = system
    agg, levels, inverse, caps = grids
    a = ppe.dense_matrix(sys_)
    a = np.where(np.asarray(sys_.inner)[:, None] & np.asarray(sys_.inner)[None, :], a, 0.0)
    p = _prolongation(agg, caps[0])
    scale = np.abs(a).max()
    for k, lv in enumerate(levels):
        expected = p.T @ a @ p
        got = np.asarray(ppe.dense_level(lv.nbr, lv.coef))
        got = got - np.diag(np.where(np.diagonal(expected) > 0, 0.0, 1.0))  # empty slots' unit
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * scale)
        a, p = expected, _prolongation(lv.parent, caps[k + 1])
    np.testing.assert_allclose(np.asarray(inverse) @ (p.T @ a @ p), np.eye(caps[-1]),
                               atol=1e-9)


def test_multilevel_preconditioner_is_spd_and_converges(system, grids):
    """The additive multilevel preconditioner (W-cycle over the grids, over-corrected by 1.5)
    is a symmetric positive-definite matrix; CG with it reaches the exact solution, in fewer
    iterations than Jacobi and at most a quarter more than an exact solve of the finest grid
    (here 36 against 31, Jacobi 60)."""
    sys_, inner = system
    agg, levels, inverse, caps = grids
    pc = ppe.multilevel(sys_, agg, levels, inverse)
    for additive in (True, False):  # and its Jacobi-smoothed multiplicative form
        m = np.asarray(jax.vmap(ppe.multilevel(sys_, agg, levels, inverse, additive))(
            jnp.eye(sys_.diag.shape[0])))
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-12 * np.abs(m).max())
        assert np.linalg.eigvalsh(m).min() > 0
    zero = jnp.zeros_like(sys_.rhs)
    exact = np.linalg.solve(ppe.dense_matrix(sys_), np.asarray(sys_.rhs))
    p_m, it_m, res_m = ppe.solve(sys_, zero, 1e-10, 2000, pc)
    assert float(res_m) <= 1e-10 * 1.01
    np.testing.assert_allclose(np.asarray(p_m), exact, rtol=1e-7, atol=1e-9 * np.abs(exact).max())
    _, it_j, _ = ppe.solve(sys_, zero, 1e-10, 2000)
    exact_fine = ppe.multilevel(sys_, agg, (), jnp.asarray(np.linalg.inv(
        np.asarray(ppe.dense_level(levels[0].nbr, levels[0].coef)))))  # the finest grid solved exactly
    _, it_e, _ = ppe.solve(sys_, zero, 1e-10, 2000, exact_fine)
    assert int(it_e) <= int(it_m) <= 1.25 * int(it_e) and int(it_m) < 0.7 * int(it_j)  # 60
