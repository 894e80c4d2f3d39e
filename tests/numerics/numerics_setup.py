"""Builders the numerics tests share: a lattice of particles with its neighbour table, and the
pressure equation of a case's initial state."""
import jax.numpy as jnp
import numpy as np

from jaxmps import solver
from jaxmps.core.config import StaticConfig
from jaxmps.models.pressure import StepContext
from jaxmps.numerics import neighbors, ppe
from jaxmps.numerics import operators as ops


def lattice(m: int, dim: int, l0: float, offset, scale=None, **cfg_keys):
    """An m^dim lattice of spacing ``l0`` (m) shifted by ``offset`` (m; nothing may depend on the
    origin), its spacing along each axis multiplied by ``scale`` (dim,) (default 1: the lattice
    the reference values come from), its neighbour table and pairs. Returns (cfg, positions,
    pairs, node indices (n, dim))."""
    ijk = np.stack(np.meshgrid(*[np.arange(m)] * dim, indexing="ij"), -1).reshape(-1, dim)
    scale = np.ones(dim) if scale is None else np.asarray(scale, float)
    x = ijk * l0 * scale + np.asarray(offset)
    cfg = StaticConfig(l0=l0, capacity=len(x), domain_lo=(-0.1,) * dim,
                       domain_hi=(m * l0 * scale.max() + 0.1,) * dim, dim=dim, **cfg_keys)
    pos = jnp.asarray(x)
    active = jnp.ones(len(x), bool)
    nbr, status = neighbors.build(pos, active, cfg, jnp.int32(0))
    assert int(status) == 0
    return cfg, pos, ops.make_pairs(pos, nbr, active), ijk


def assembled(system: ppe.PPESystem) -> np.ndarray:
    """The dense matrix of ``system`` (:func:`ppe.dense_matrix`), checked first against the
    matrix-free product on a random vector (1e-12 of the largest entry)."""
    a = ppe.dense_matrix(system)
    v = np.random.default_rng(1).standard_normal(a.shape[0])
    np.testing.assert_allclose(np.asarray(system.matvec(jnp.asarray(v))), a @ v, rtol=1e-12,
                               atol=1e-12 * np.abs(a).max())
    return a


def initial_ppe(case) -> tuple[ppe.PPESystem, jnp.ndarray]:
    """The PPE of ``case`` at its initial state, and its (N,) inner mask: the step's members and
    surface rows, with a source that has structure (1 + 0.1 z / m at the inner rows, compressing
    the bottom)."""
    s, cfg, prm = case.state, case.cfg, case.params
    member = solver.phases.start(s).member
    pairs = ops.make_pairs(s.position, s.nbr, s.active)
    w_lap = ops.weight(pairs, cfg.re_lap * cfg.l0, member)
    w_pnd = ops.weight(pairs, cfg.re_pnd * cfg.l0, s.active)
    n = ops.number_density(w_pnd, s.capacity)
    ctx = StepContext(cfg, prm, s.pnd, s.pnd_prev, pairs, w_pnd, None, w_lap, n, s.velocity, member)
    inner = member & ~case.model.surface(ctx)
    rhs = jnp.where(inner, 1.0 + 0.1 * s.position[:, -1], 0.0)
    a_lap = 2 * cfg.dim / (cfg.lam * cfg.n0_lap)
    return ppe.assemble_system(pairs.idx, w_lap, inner, member, rhs, prm.rho, prm.alpha, prm.dt,
                               a_lap), inner
