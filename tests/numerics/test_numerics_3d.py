"""The operators, the cell list and the PPE in three dimensions: exact on the cubic lattice,
equal to brute force, the matrix-free PPE equal to its assembled SPD matrix, and the multigrid
hierarchy's 27-cell Galerkin products."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numerics_setup import assembled, initial_ppe
from numerics_setup import lattice as make_lattice

from jaxmps.core.config import StaticConfig, lattice_reference
from jaxmps.numerics import neighbors
from jaxmps.numerics import operators as ops
from jaxmps.numerics.ppe import multigrid

L0 = 0.05


@pytest.mark.parametrize("re,n0,N0", [(2.1, 14.4186, 32), (3.1, 54.3212, 122)])
def test_cubic_lattice_reference(re, n0, N0):
    """n0 = sum over the cubic lattice's nodes within re of (re / r - 1); N0 their count; lambda
    = sum r^2 w / sum w. Counted by hand: 6 + 12 + 8 + 6 nodes at r = 1, sqrt 2, sqrt 3, 2 within
    2.1 l0."""
    ref = lattice_reference(re, dim=3)
    assert ref["N0"] == N0
    assert ref["n0"] == pytest.approx(n0, abs=1e-4)
    if re == 2.1:
        w = [(2.1 / r - 1, k) for r, k in ((1, 6), (2**0.5, 12), (3**0.5, 8), (2, 6))]
        assert ref["n0"] == pytest.approx(sum(k * v for v, k in w), rel=1e-12)
        lam = sum(k * v * r**2 for (v, k), r in zip(w, (1, 2**0.5, 3**0.5, 2))) / ref["n0"]
        assert ref["lam"] == pytest.approx(lam, rel=1e-12)


@pytest.fixture(scope="module")
def lattice():
    """A 13^3 cubic lattice (l0 = 0.05 m) with its neighbour table; interior: every neighbour
    within 3.1 l0 exists (4 layers from each face)."""
    m = 13
    cfg, pos, pairs, ijk = make_lattice(m, 3, L0, (0.013, -0.02, 0.007), max_neighbors=240,
                                   cell_capacity=256)
    interior = np.all((ijk >= 4) & (ijk < m - 4), axis=1)
    return cfg, pos, pairs, interior


def test_gradient_divergence_and_number_density_are_exact(lattice):
    cfg, pos, pairs, interior = lattice
    a = jnp.array([3.0, -1.5, 0.75])
    w = ops.weight(pairs, cfg.re_grad * cfg.l0)
    g = ops.gradient(pairs, w, pos @ a + 7.0, cfg.n0_grad, dim=3)
    np.testing.assert_allclose(np.asarray(g)[interior], np.broadcast_to(a, (interior.sum(), 3)),
                               rtol=1e-12, atol=1e-10)
    A = jnp.array([[1.5, -2.0, 0.3], [0.7, 0.25, -1.0], [0.1, 0.2, -0.5]])
    div = ops.divergence(pairs, w, pos @ A.T + 0.3, cfg.n0_grad, dim=3)
    np.testing.assert_allclose(np.asarray(div)[interior], 1.25, rtol=1e-10)
    n = np.asarray(ops.number_density(ops.weight(pairs, cfg.re_pnd * cfg.l0)))
    np.testing.assert_allclose(n[interior], cfg.n0_pnd, rtol=1e-12)
    assert np.all(np.asarray(ops.neighbour_count(w))[interior] == cfg.N0)


@pytest.mark.parametrize("re", [2.1, 3.1])
def test_laplacian_of_quadratic_field_is_exact(lattice, re):
    cfg, pos, pairs, interior = lattice
    cfg = cfg.replace(re_lap=re)
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    phi = 2.0 * x**2 - y**2 + 0.5 * z**2 + 3.0 * x * z - y * z + x - 4.0 * z  # laplacian 3
    lap = ops.laplacian(pairs, ops.weight(pairs, re * cfg.l0), phi, cfg.n0_lap, cfg.lam, dim=3)
    np.testing.assert_allclose(np.asarray(lap)[interior], 3.0, rtol=1e-10)


def test_corrected_gradient_is_exact_on_faces_edges_and_corners(lattice):
    """On the lattice's faces, edges and corners (truncated neighbourhoods: det C 0.35, 0.12,
    0.041) the plain gradient of a linear field is far off and C^-1 g is exact."""
    cfg, pos, pairs, _ = lattice
    a = jnp.array([3.0, -1.5, 0.75])
    w = ops.weight(pairs, cfg.re_grad * cfg.l0)
    g = np.asarray(ops.gradient(pairs, w, pos @ a, cfg.n0_grad, dim=3))
    C = ops.corrective_matrix(pairs, w, cfg.n0_grad, dim=3)
    truncated = np.asarray(ops.number_density(w)) < cfg.n0_grad - 1e-9
    assert truncated.sum() > 1000 and np.max(np.abs(g[truncated] - np.asarray(a))) > 1.0
    gc = np.asarray(ops.corrected(C, jnp.asarray(g), 1.0))
    np.testing.assert_allclose(gc, np.broadcast_to(a, gc.shape), rtol=1e-10, atol=1e-9)
    _, det = ops.adjugate(C)
    corner = 0  # the node at (0, 0, 0): three faces cut
    assert float(det[corner]) == pytest.approx(0.0407, abs=1e-3)


def test_adjugate_inverts_3x3_matrices():
    rng = np.random.default_rng(3)
    m = rng.standard_normal((50, 3, 3)) + 3 * np.eye(3)
    adj, det = ops.adjugate(jnp.asarray(m))
    np.testing.assert_allclose(np.asarray(det), np.linalg.det(m), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(adj) / np.asarray(det)[:, None, None], np.linalg.inv(m),
                               rtol=1e-10, atol=1e-12)


def _cloud_cfg(n=1500, seed=0):
    """A random cloud (l0 = 0.03 m, ~125 neighbours within the cutoff) in a 0.5 x 0.3 x 0.4 m
    box, some slots inactive."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, 3)) * np.array([0.5, 0.3, 0.4])
    active = rng.random(n) > 0.1
    cfg = StaticConfig(l0=0.03, capacity=n, domain_lo=(-0.05,) * 3, domain_hi=(0.55, 0.35, 0.45),
                       max_neighbors=224, cell_capacity=320, dim=3)
    return jnp.asarray(x), jnp.asarray(active), cfg


def test_cell_list_equals_brute_force():
    x, active, cfg = _cloud_cfg()
    assert len(cfg.grid_shape) == 3
    nbr, status = jax.jit(lambda x, a: neighbors.build(x, a, cfg, jnp.int32(0)))(x, active)
    assert int(status) == 0
    ref = neighbors.brute_force(x, active, cfg.cutoff)
    idx = np.asarray(nbr.idx)
    assert [set(int(j) for j in row if j < len(x)) for row in idx] == ref
    near = neighbors.brute_force(x, active, cfg.near_cutoff)
    n_near = np.asarray(nbr.near_count)
    assert [set(idx[i, :n_near[i]].tolist()) for i in range(len(ref))] == near


def test_kept_table_is_complete_under_random_relative_motion():
    """While needs_rebuild says no, every pair within r_max is in the kept table (random
    relative displacements around the skin, in 3D)."""
    x, active, cfg = _cloud_cfg(seed=1)
    nbr, _ = neighbors.build(x, active, cfg, jnp.int32(0))
    rng = np.random.default_rng(2)
    kept = rebuilt = 0
    for scale in (0.1, 0.2, 0.3, 0.45, 0.6):
        d = rng.standard_normal(x.shape) * scale * cfg.skin * cfg.l0 / 3
        y = x + jnp.asarray(d)
        if bool(neighbors.needs_rebuild(nbr, y, active, cfg)):
            rebuilt += 1
            continue
        kept += 1
        table = [set(int(j) for j in row if j < len(x)) for row in np.asarray(nbr.idx)]
        ref = neighbors.brute_force(y, active, cfg.r_max)
        assert all(r <= t for r, t in zip(ref, table))
    assert kept and rebuilt


@pytest.fixture(scope="module")
def system3d():
    """The PPE of a small 3D hydrostatic tank (dx = 0.05 m, 0.3 m of water) at its start."""
    import jaxmps

    case = jaxmps.make_case("hydrostatic", dim=3, dx=0.05, tank_width=0.3, tank_breadth=0.3,
                            depth=0.3, tank_height=0.4, model="ip1")
    assert case.cfg.dim == 3 and case.state.position.shape[1] == 3
    system, _ = initial_ppe(case)
    return case, system


def test_matrix_free_ppe_equals_its_assembled_spd_matrix(system3d):
    _, sys_ = system3d
    a = assembled(sys_)
    np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12 * np.abs(a).max())
    assert np.linalg.eigvalsh(a).min() > 0
    assert int(np.sum(np.asarray(sys_.inner))) > 200


def test_grid_hierarchy_is_a_galerkin_product_on_27_cells(system3d):
    """Level 1 on 3.2 l0 cubes couples each cell to its 27 neighbours exactly as P^T A P; the
    multilevel preconditioner is symmetric positive definite and CG with it converges to the
    exact solution (on this tiny tank, six particles deep, no faster than Jacobi: 26 against
    21 iterations)."""
    from jaxmps.numerics import ppe
    case, sys_ = system3d
    cfg = case.cfg
    x = case.state.position[:cfg.rows]
    inner = np.asarray(sys_.inner)
    cell = 3.2 * cfg.l0
    shape = tuple(int(np.ceil((h - lo) / cell)) + 1 for lo, h in zip(cfg.domain_lo, cfg.domain_hi))
    c = np.floor((np.asarray(x)[inner] - np.asarray(cfg.domain_lo)) / cell).astype(int)
    caps = (len(np.unique(c, axis=0)), len(np.unique(c // 2, axis=0)))
    agg, levels, inverse = ppe.grid_hierarchy(sys_, x, cell, cfg.domain_lo, shape, caps)
    assert levels[0].nbr.shape[1] == multigrid.stencil_size(3) == 27
    a = ppe.dense_matrix(sys_)
    a = np.where(inner[:, None] & inner[None, :], a, 0.0)
    idx = np.asarray(agg)
    p = np.zeros((len(idx), caps[0]))
    p[np.arange(len(idx))[idx < caps[0]], idx[idx < caps[0]]] = 1.0
    expected = p.T @ a @ p
    got = np.asarray(ppe.dense_level(levels[0].nbr, levels[0].coef))
    got = got - np.diag(np.where(np.diagonal(expected) > 0, 0.0, 1.0))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(a).max())
    pc = ppe.multilevel(sys_, agg, levels, inverse)
    m = np.asarray(jax.vmap(pc)(jnp.eye(sys_.diag.shape[0])))
    np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-12 * np.abs(m).max())
    assert np.linalg.eigvalsh(m).min() > 0
    exact = np.linalg.solve(ppe.dense_matrix(sys_), np.asarray(sys_.rhs))
    sol, _, res = ppe.solve(sys_, jnp.zeros_like(sys_.rhs), 1e-10, 2000, pc)
    assert float(res) <= 1e-10 * 1.01
    np.testing.assert_allclose(np.asarray(sol), exact, rtol=1e-7, atol=1e-9 * np.abs(exact).max())
