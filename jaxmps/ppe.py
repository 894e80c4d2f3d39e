"""The pressure Poisson equation (PPE) as a matrix-free symmetric positive-definite operator.

Sign-flipped, divided by rho, as in MPS-Basic and the Koshizuka-lab sample code (``method.md``
§2.2). For an inner row i (an unknown):

    A_ii p_i - sum_{j inner} c_ij p_j = b_i,   c_ij = a_L w_lap(r_ij) / rho,  a_L = 2d/(lambda n0)
    A_ii = diag_scale * sum_{j fluid or wall} c_ij + alpha / dt^2

Surface neighbours add to A_ii but their columns are dropped (p_j = 0 there); surface and ignored
rows are identity rows with b = 0. ``diag_scale`` is IP2's quasi-compressibility c (1 otherwise).
With c_ij = c_ji the matrix is symmetric; it is positive definite when every connected cluster of
inner particles touches a Dirichlet row or alpha > 0.

The solve is preconditioned conjugate gradients (Jacobi, or Jacobi plus a coarse correction on
aggregates whose coarse problem is solved densely, :func:`two_level`, or by a multigrid cycle over
aggregated grids, :func:`multilevel`) in a ``lax.while_loop`` that reports its iteration count and
final relative residual (``jax.scipy.sparse.linalg.cg`` reports neither). It is
wrapped in ``lax.custom_linear_solve`` so that gradients go through the adjoint linear solve
(implicit differentiation) rather than through the CG iterations.
"""
from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from .neighbors import pack_rows
from .operators import gather

if TYPE_CHECKING:
    from .config import StaticConfig


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PPESystem:
    """One step's PPE in matrix-free form, on the R rows of the neighbour table (the first R
    slots: the dummies stored after them are never unknowns).

    Attributes:
      idx: (R, K) neighbour indices (padding and the slots from R on carry no coefficient).
      offdiag: (R, K) coefficients c_ij for inner-inner pairs (0 elsewhere), m/kg.
      diag: (R,) A_ii for inner rows (m/kg), 1 for the others.
      inner: (R,) bool, row is an unknown.
      rhs: (R,) b_i, 1/s^2 (0 on non-inner rows).
    """

    idx: jax.Array
    offdiag: jax.Array
    diag: jax.Array
    inner: jax.Array
    rhs: jax.Array

    def matvec(self, p: jax.Array) -> jax.Array:
        """A p for a (R,) pressure vector, Pa -> 1/s^2 (entries of ``idx`` from R on have a
        zero coefficient: the clamped gather reads any finite value there).

        Written as K column-wise multiply-adds rather than a gather followed by a row sum: XLA
        then emits one loop fusion (gathers, products and sum in one pass), while the row sum
        becomes a separate library reduce that re-reads the gathered (N, K) array (measured on
        one CPU core, N = 4428, K = 36: 112-132 us against 186-227 us per product)."""
        acc = self.diag * p
        for k in range(self.idx.shape[1]):  # static K: unrolled
            acc = acc - self.offdiag[:, k] * gather(p, self.idx[:, k], masked=True)  # 0 in padding
        return acc


def assemble_system(idx, w_lap, inner, member, rhs, rho, alpha, dt, a_lap,
                    diag_scale=1.0) -> PPESystem:
    """Build the matrix-free PPE.

    Args:
      idx: (R, K) neighbour indices, rows of the first R slots.
      w_lap: (R, K) weights at the Laplacian radius (any kinds; masked here).
      inner: (N,) bool, slots that are unknowns (none from R on).
      member: (N,) bool, particles that are part of the system (fluid and wall, not ignored).
      rhs: (N,) source b_i, 1/s^2 (used on inner rows only).
      rho: density, kg/m^3; alpha: compressibility, 1/Pa; dt: time step, s.
      a_lap: 2d / (lambda n0_lap), 1/m^2.
      diag_scale: multiplier of sum_j c_ij on the diagonal (IP2's c).

    Returns:
      the system on the R rows (:class:`PPESystem`).
    """
    m = idx.shape[0]
    # clamped gathers (no bounds test per entry): w_lap, and so c, is 0 in the padding slots
    c = (a_lap / rho) * w_lap * gather(member, idx, masked=True)
    inner_i = inner[:m]
    diag = jnp.where(inner_i, diag_scale * jnp.sum(c, axis=1) + alpha / dt**2, 1.0)
    offdiag = jnp.where(inner_i[:, None] & gather(inner, idx, masked=True), c, 0.0)
    return PPESystem(idx=idx, offdiag=offdiag, diag=diag, inner=inner_i,
                     rhs=jnp.where(inner_i, rhs[:m], 0.0))


def compact(system: PPESystem, width: int) -> tuple[PPESystem, jax.Array]:
    """The same system with its off-diagonal entries packed into ``width`` columns.

    A CG iteration is dominated by the matvec's gather over the table, whose cost is
    proportional to the table width; most of the neighbour table (built at the largest radius
    plus the skin) holds pairs that are not inner-inner pairs within the Laplacian radius.
    Packing once per step makes every matvec gather only those (measured at dx = 0.01: 48
    columns -> 36, matvec -25 %). Entries keep their row order; the gradient flows through the
    packed coefficients (a gather of the original table).

    Args:
      system: the assembled PPE, (R, K) tables.
      width: static number of columns to keep.

    Returns:
      (system with (R, width) tables (padding index R), overflow): ``overflow`` is True when some row has more
      than ``width`` nonzero entries (the packed system would then be wrong: the caller sets a
      status bit and the driver grows the capacity).
    """
    n, k = system.idx.shape
    cols = jnp.broadcast_to(jnp.arange(k, dtype=jnp.int32), (n, k))
    col, count, _ = pack_rows(system.offdiag != 0, cols, width, k)  # unused slots: column k
    # flat positions into the tables with a zero/padding column k appended (1-D gathers: XLA's
    # CPU take_along_axis builds (N, width, 2) index tuples and is ~2x slower)
    src = col + (k + 1) * jnp.arange(n, dtype=jnp.int32)[:, None]
    idx = jnp.pad(system.idx, ((0, 0), (0, 1)), constant_values=n).ravel()[src]
    off = jnp.pad(system.offdiag, ((0, 0), (0, 1))).ravel()[src]
    return dataclasses.replace(system, idx=idx, offdiag=off), jnp.max(count) > width


def dense_matrix(system: PPESystem):
    """Assemble A as a dense numpy array (tests and small-system checks only)."""
    import numpy as np

    n = system.diag.shape[0]
    a = np.diag(np.asarray(system.diag, dtype=np.float64))
    idx = np.asarray(system.idx)
    off = np.asarray(system.offdiag, dtype=np.float64)
    rows = np.broadcast_to(np.arange(n)[:, None], idx.shape)
    keep = idx < n
    np.add.at(a, (rows[keep], idx[keep]), -off[keep])
    return a


def pcg(matvec, b, x0, precond, tol, maxiter):
    """Preconditioned conjugate gradients.

    Args:
      matvec: x -> A x (A symmetric positive definite).
      b, x0: (N,) right-hand side and initial guess.
      precond: r -> M^-1 r, a symmetric positive-definite preconditioner.
      tol: stop when |b - A x| <= tol |b|. maxiter: iteration limit.

    Returns:
      (x, iterations, relative_residual): the residual is recomputed from x (the recurrence
      drifts slightly from it in floating point).
    """
    bnorm = jnp.sqrt(jnp.vdot(b, b))
    tiny = jnp.finfo(b.dtype).tiny
    r0 = b - matvec(x0)
    z0 = precond(r0)
    rz0 = jnp.vdot(r0, z0)
    thresh2 = (tol * bnorm) ** 2

    def cond(carry):
        return (carry[4] > thresh2) & (carry[5] < maxiter)

    def body(carry):  # |r|^2 for the stopping test is computed beside r.z (no extra pass)
        x, r, p, rz, _, k = carry
        ap = matvec(p)
        alpha = rz / jnp.maximum(jnp.vdot(p, ap), tiny)
        x = x + alpha * p
        r = r - alpha * ap
        z = precond(r)
        rz_new, rr = jnp.vdot(r, z), jnp.vdot(r, r)
        p = z + (rz_new / jnp.maximum(rz, tiny)) * p
        return x, r, p, rz_new, rr, k + 1

    carry = (x0, r0, z0, rz0, jnp.vdot(r0, r0), jnp.int32(0))
    x, r, _, _, _, k = jax.lax.while_loop(cond, body, carry)
    res_vec = b - matvec(x)
    # the 2-norm scaled by the max-norm (overflow-safe, as BLAS nrm2). Two reductions of the
    # one product also make XLA's CPU backend keep A x one loop fusion: fused into a single
    # reduction it splits it into K gathers and a library reduce (~1 ms a step at dx 0.01,
    # as much as three CG iterations)
    scale = jnp.maximum(jnp.max(jnp.abs(res_vec)), tiny)
    res = scale * jnp.sqrt(jnp.sum((res_vec / scale) ** 2)) / jnp.maximum(bnorm, tiny)
    return x, k, jnp.where(bnorm > 0, res, 0.0)


def jacobi(system: PPESystem):
    """M^-1 r = r / A_ii."""
    inv_diag = 1.0 / system.diag
    return lambda r: inv_diag * r


def aggregates(position, inner, cell: float, lo, shape, capacity: int):
    """Aggregate index of every inner row: the square cell of side ``cell`` (m) it lies in,
    numbered compactly among occupied cells (a scan over the coarse grid's occupancy, no sort).
    Non-inner rows (and cells beyond ``capacity``) get index ``capacity`` (no coarse
    correction: the preconditioner stays symmetric positive definite, only weaker).

    Returns:
      (agg (R,) int32, n_occupied () int32).
    """
    c = _grid_cell(position, cell, lo, shape)
    big = shape[0] * shape[1]
    raw = jnp.where(inner, c[:, 0] + shape[0] * c[:, 1], big)
    rank, n_occupied = _rank_occupied(raw, big, capacity)
    return jnp.concatenate([rank, jnp.full((1,), capacity, jnp.int32)])[raw], n_occupied


def _grid_cell(position, cell: float, lo, shape) -> jax.Array:
    """(M, 2) int32 cell of each position (m) on the grid of square cells of side ``cell`` (m)
    from ``lo``, clipped to ``shape``."""
    c = jnp.floor((position - jnp.asarray(lo, position.dtype)) / cell).astype(jnp.int32)
    return jnp.clip(c, 0, jnp.asarray(shape) - 1)


def _rank_occupied(raw, n_cells: int, capacity: int):
    """Compact numbering of the occupied cells of a grid (a scan over its occupancy, no sort).

    Args:
      raw: (M,) flat cell of each member (``n_cells`` = none).

    Returns:
      (rank (n_cells,) int32: each cell's number among the occupied ones, ``capacity`` for empty
      cells and those beyond the capacity; n_occupied () int32).
    """
    occupied = jnp.zeros(n_cells + 1, jnp.int32).at[raw].set(1)[:n_cells]
    rank = jax.lax.associative_scan(jnp.add, occupied) - 1
    rank = jnp.where((occupied > 0) & (rank < capacity), rank, capacity).astype(jnp.int32)
    return rank, jnp.sum(occupied)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CoarseLevel:
    """The coarse level of the two-level preconditioners, kept from step to step.

    Attributes:
      agg: (R,) int32 aggregate of each table row when the level was built (:func:`aggregates`;
        ``capacity`` = none).
      inverse: (nc, nc) explicit inverse of the coarse matrix P^T A P then, kg/m (the units of
        A^-1), in float32 (:data:`COARSE_DTYPE`): the preconditioner only steers CG, and the
        dense product per CG iteration then moves half the bytes (dam break dx 0.01, IP1: 0.958
        of the step, the same CG iterations).
      age: () int32 pressure solves preconditioned with it so far.
      uncovered: () int32 unknowns without an aggregate when it was built (cells beyond the
        capacity).
      levels: the multilevel solve's :class:`GridLevel` per grid but the coarsest, whose
        matrix ``inverse`` then inverts (empty: ``inverse`` inverts the aggregates' matrix).

    A particle keeps its aggregate while the level is kept, and rows that are not unknowns now
    drop out (they are identity rows), so P stays the prolongation the coarse matrix was built
    with; only the matrix is from an earlier step. Any piecewise-constant P and any symmetric
    positive-definite coarse matrix give a symmetric positive-definite preconditioner: a kept
    level only weakens it, and CG still converges to the same tolerance. (Mapping today's rows
    through the kept cell numbering instead puts rows into aggregates whose coarse matrix never
    saw them: on the dam break at dx 0.01, 32.7 CG iterations a step against 31.1 this way.)
    Applying the explicit inverse is one dense (nc, nc) product per CG iteration, ~5x faster on
    a CPU than the two triangular solves of a Cholesky factor (nc = 304: 11 against 57 us);
    building it costs about two factorisations, which the refresh interval amortises.
    """

    agg: jax.Array
    inverse: jax.Array
    age: jax.Array
    uncovered: jax.Array
    levels: tuple = ()


#: a kept coarse level is rebuilt early when the unknowns outside its aggregates grew by more than
#: this fraction of the unknowns (:func:`refresh`). On the dam break at dx 0.01 BP's free-surface
#: flags change fast: kept for 8 steps its level cost 38.1 CG iterations a step against 28.8 when
#: rebuilt every step; with this rule 33.1 (a 1 % threshold rebuilds so often that the step is
#: slower than rebuilding every step). IP1's and IP2's flags change slowly: the rule never fires.
STALE_FRACTION = 0.03


def coarse_matrix(system: PPESystem, agg: jax.Array, capacity: int) -> jax.Array:
    """P^T A P, (capacity, capacity) m/kg, for the aggregates ``agg`` (from :func:`aggregates`);
    empty aggregates get a unit diagonal so that the matrix stays invertible."""
    nc = capacity
    jagg = gather(agg, system.idx, nc)
    ac = jnp.zeros((nc + 1, nc + 1), system.diag.dtype)
    ac = ac.at[agg, agg].add(jnp.where(system.inner, system.diag, 0.0))
    ac = ac.at[jnp.broadcast_to(agg[:, None], jagg.shape), jagg].add(-system.offdiag)
    ac = ac[:nc, :nc]
    return ac + jnp.diag(jnp.where(jnp.diagonal(ac) <= 0, 1.0, 0.0))


def coarse_inverse(system: PPESystem, agg: jax.Array, capacity: int) -> jax.Array:
    """(P^T A P)^-1, (capacity, capacity) kg/m, symmetric to rounding."""
    ac = coarse_matrix(system, agg, capacity)
    inv = jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(ac), True),
                                     jnp.eye(capacity, dtype=ac.dtype))
    return 0.5 * (inv + inv.T)


#: precision of a kept coarse level's inverse (:class:`CoarseLevel`)
COARSE_DTYPE = jnp.float32


def stale_coarse_level(n: int, capacity: int, levels: tuple[int, ...] = ()) -> CoarseLevel:
    """A placeholder level for ``n`` table rows (``StaticConfig.rows``): no aggregates, and an age that
    makes the first step build a real one (:func:`refresh`). ``levels``: the capacities of the
    coarser grids of a multilevel solve (``StaticConfig.coarse_levels``)."""
    caps = (capacity,) + tuple(levels)
    grids = tuple(GridLevel(nbr=jnp.full((c, 9), c, jnp.int32), coef=jnp.zeros((c, 9), COARSE_DTYPE),
                            parent=jnp.full((c,), c2, jnp.int32))
                  for c, c2 in zip(caps[:-1], caps[1:]))
    return CoarseLevel(agg=jnp.full((n,), capacity, jnp.int32),
                       inverse=jnp.zeros((caps[-1], caps[-1]), COARSE_DTYPE), age=jnp.int32(2**30),
                       uncovered=jnp.int32(0), levels=grids)


def same_layout(a: CoarseLevel, b: CoarseLevel) -> bool:
    """Whether two levels have the same structure and shapes (one can stand in for the other in
    a compiled step)."""
    shapes = lambda lv: jax.tree.map(jnp.shape, lv)  # noqa: E731
    return (jax.tree.structure(a) == jax.tree.structure(b)) and shapes(a) == shapes(b)


def refresh(level: CoarseLevel, system: PPESystem, position: jax.Array, cfg: "StaticConfig",
            decide=lambda flag: flag) -> tuple[CoarseLevel, jax.Array]:
    """The coarse level for this step's solve, and this step's aggregates.

    The level is rebuilt from ``system`` at ``position`` (m, (R, 2), the system's rows) once it has served
    ``cfg.coarse_refresh`` solves, or sooner when the unknowns outside its aggregates (rows that
    became unknowns since) grew by more than :data:`STALE_FRACTION` of today's unknowns; else it
    is kept with its age advanced. ``decide`` turns the per-member predicate into the one the
    ``cond`` branches on (:func:`jaxmps.neighbors.batch_any` under a named ``vmap`` axis).

    Returns:
      (level, agg): the level to keep, and this step's aggregates (the level's, with rows that
      are not unknowns now set to ``cfg.coarse_capacity``), (R,) int32.
    """
    cap = cfg.coarse_capacity

    def uncovered_by(agg):
        return jnp.sum(system.inner & (agg >= cap)).astype(jnp.int32)

    def rebuild():
        dtype = level.inverse.dtype  # the level's own
        if cfg.coarse_levels:
            agg, grids, inverse = grid_hierarchy(
                system, position, cfg.coarse_cell * cfg.l0, cfg.domain_lo, cfg.coarse_shape,
                cfg.coarse_capacities)
            grids = tuple(dataclasses.replace(g, coef=g.coef.astype(o.coef.dtype))
                          for g, o in zip(grids, level.levels))
        else:
            agg, _ = aggregates(position, system.inner, cfg.coarse_cell * cfg.l0, cfg.domain_lo,
                                cfg.coarse_shape, cap)
            grids, inverse = (), coarse_inverse(system, agg, cap)
        return CoarseLevel(agg=agg, inverse=inverse.astype(dtype), age=jnp.int32(0),
                           uncovered=uncovered_by(agg), levels=grids)

    uncovered = uncovered_by(level.agg)
    need = ((level.age >= cfg.coarse_refresh)
            | (uncovered - level.uncovered > STALE_FRACTION * jnp.sum(system.inner)))
    level = jax.lax.cond(decide(need), rebuild, lambda: level)
    return (dataclasses.replace(level, age=level.age + 1),
            jnp.where(system.inner, level.agg, cap).astype(jnp.int32))


def two_level(system: PPESystem, agg: jax.Array, inverse: jax.Array, omega: float = 2.0 / 3.0,
              additive: bool = False):
    """Symmetric two-level preconditioner: damped-Jacobi pre-smoothing, an exact coarse
    correction on aggregates (piecewise-constant prolongation P, the coarse matrix P^T A P
    applied through its explicit inverse), damped-Jacobi post-smoothing (``performance.md``: the
    iteration count then barely grows with resolution). Costs two extra matvecs per CG
    iteration; ``additive`` (M^-1 = D^-1 + P Ac^-1 P^T) costs none, at more iterations.

    Args:
      agg: (R,) aggregate of each row (``nc`` = none), from :func:`aggregates` or :func:`refresh`.
      inverse: (nc, nc) inverse coarse matrix (:func:`coarse_inverse`, or a kept level's).
      omega: Jacobi damping; < 2 / lambda_max(D^-1 A) keeps M positive definite
        (lambda_max <= 2 for this diagonally dominant A).
    """
    return multilevel(system, agg, (), inverse, additive=additive, omega=omega)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GridLevel:
    """One level of the multilevel preconditioner's coarse hierarchy: the occupied cells of a
    square grid, numbered compactly up to a capacity C, each coupled to the 3 x 3 cells around it.

    Attributes:
      nbr: (C, 9) compact index of the cell at offset (a - 1, b - 1) in column 3a + b (C = none:
        off the grid, empty, or beyond the capacity).
      coef: (C, 9) the Galerkin matrix P^T A P in that pattern, m/kg (the diagonal in column 4;
        empty slots are zero rows).
      parent: (C,) the cell of the next, twice coarser grid that holds this one (its capacity =
        none).
    """

    nbr: jax.Array
    coef: jax.Array
    parent: jax.Array

    def matvec(self, x: jax.Array) -> jax.Array:
        """The level's matrix times a (C,) vector."""
        xp = jnp.concatenate([x, jnp.zeros((1,), x.dtype)])
        return sum(self.coef[:, k] * xp[self.nbr[:, k]] for k in range(9))


def _compact_cells(cell_xy, valid, shape, capacity: int):
    """Number the occupied cells of a grid compactly (:func:`_rank_occupied`), with their grid
    cells and neighbours.

    Args:
      cell_xy: (M, 2) int32 grid cell of each member, clipped to ``shape``; valid: (M,) bool.
      shape: (nx, ny) static; capacity: static number of compact cells kept.

    Returns:
      (index (M,) compact cell of each member (``capacity`` = none), xy (capacity, 2) grid
      cell of each compact cell, nbr (capacity, 9) compact neighbours as in
      :attr:`GridLevel.nbr`).
    """
    nx, ny = shape
    big = nx * ny
    raw = jnp.where(valid, cell_xy[:, 0] * ny + cell_xy[:, 1], big)
    rank, _ = _rank_occupied(raw, big, capacity)
    index = jnp.concatenate([rank, jnp.full((1,), capacity, jnp.int32)])[raw]
    flat = jnp.zeros(capacity + 1, jnp.int32).at[rank].set(jnp.arange(big, dtype=jnp.int32))
    used = jnp.zeros(capacity + 1, bool).at[rank].set(True)[:capacity]
    xy = jnp.stack([flat[:capacity] // ny, flat[:capacity] % ny], axis=1)
    grid = jnp.pad(rank.reshape(nx, ny), 1, constant_values=capacity)
    nbr = jnp.stack([grid[xy[:, 0] + a, xy[:, 1] + b] for a in range(3) for b in range(3)], axis=1)
    return index, xy, jnp.where(used[:, None], nbr, capacity).astype(jnp.int32)


def _galerkin(row, col, value, xy, capacity: int):
    """Scatter entries (row, col, value) of a fine matrix into the (capacity, 9) pattern of the
    coarse cells ``row`` and ``col`` (compact, ``capacity`` = none; xy: their grid cells)."""
    ok = (row < capacity) & (col < capacity)
    xyp = jnp.concatenate([xy, jnp.zeros((1, 2), xy.dtype)])
    d = jnp.clip(xyp[col] - xyp[row], -1, 1)  # neighbours by construction: the clip is a guard
    slot = 3 * (d[..., 0] + 1) + d[..., 1] + 1
    out = jnp.zeros(9 * capacity + 1, value.dtype)
    out = out.at[jnp.where(ok, 9 * row + slot, 9 * capacity)].add(jnp.where(ok, value, 0.0))
    return out[:9 * capacity].reshape(capacity, 9)


def _dense(nbr, coef):
    """The (C, C) matrix of a compact level; empty slots get a unit diagonal."""
    c = nbr.shape[0]
    rows = jnp.broadcast_to(jnp.arange(c)[:, None], nbr.shape)
    a = jnp.zeros((c, c + 1), coef.dtype).at[rows, nbr].add(coef)[:, :c]
    return a + jnp.diag(jnp.where(jnp.diagonal(a) <= 0, 1.0, 0.0))


def grid_hierarchy(system: PPESystem, position, cell: float, lo, shape, capacities):
    """The coarse hierarchy of :func:`multilevel` for this system.

    Level 1 aggregates the inner rows by square cells of side ``cell`` (m, at least the
    Laplacian radius, so that every inner-inner pair lies in one cell or two neighbouring
    ones and P^T A P is exactly a 3 x 3 pattern); each further level aggregates 2 x 2 cells of
    the one before (the Galerkin product of a 3 x 3 pattern is again one). The last level is
    inverted densely.

    Args:
      position: (R, 2) m, the rows' positions; lo: grid origin (m); shape: level 1's (nx, ny).
      capacities: static compact cells kept per level, finest first (the last <= a few hundred).

    Returns:
      (agg (R,) level-1 cell of each row (capacities[0] = none: not an unknown, or beyond the
      capacity), levels (GridLevel per level but the last), inverse (C_L, C_L) of the last
      level's matrix).
    """
    shape = tuple(int(s) for s in shape)
    agg, xy, nbr = _compact_cells(_grid_cell(position, cell, lo, shape), system.inner, shape,
                                  capacities[0])
    # level 1: the fine system's entries moved onto cells
    cj = gather(agg, system.idx, masked=True)  # padding has a zero coefficient
    ci = jnp.broadcast_to(agg[:, None], cj.shape)
    coef = _galerkin(ci, jnp.where(system.offdiag != 0, cj, capacities[0]), -system.offdiag, xy,
                     capacities[0])
    coef = coef + _galerkin(agg, agg, jnp.where(system.inner, system.diag, 0.0), xy, capacities[0])
    levels = []
    for cap in capacities[1:]:
        shape = tuple(-(-s // 2) for s in shape)
        used = nbr[:, 4] < capacities[len(levels)]
        parent, xy2, nbr2 = _compact_cells(xy // 2, used, shape, cap)
        pp = jnp.concatenate([parent, jnp.full((1,), cap, jnp.int32)])
        coef2 = _galerkin(jnp.broadcast_to(parent[:, None], nbr.shape), pp[nbr], coef, xy2, cap)
        levels.append(GridLevel(nbr=nbr, coef=coef, parent=parent))
        xy, nbr, coef = xy2, nbr2, coef2
    a = _dense(nbr, coef)
    inv = jax.scipy.linalg.cho_solve((jnp.linalg.cholesky(a), True), jnp.eye(a.shape[0], dtype=a.dtype))
    return agg, tuple(levels), 0.5 * (inv + inv.T)


def _restrict(level: GridLevel, r: jax.Array, n_coarse: int) -> jax.Array:
    return jax.ops.segment_sum(r, level.parent, n_coarse + 1)[:n_coarse]


def _prolong(level: GridLevel, e: jax.Array) -> jax.Array:
    return jnp.concatenate([e, jnp.zeros((1,), e.dtype)])[level.parent]


def v_cycle(levels: tuple, inverse: jax.Array, r: jax.Array, omega: float = 2.0 / 3.0,
            sweeps: int = 1, gamma: int = 1, alpha: float = 1.0) -> jax.Array:
    """One symmetric multigrid cycle from zero for the matrix of ``levels[0]`` (the coarsest
    level, after ``levels``, is solved with its explicit ``inverse``): ``sweeps`` damped Jacobi
    sweeps before and after the coarse correction, which takes ``gamma`` cycles of its own
    (1: V-cycle, 2: W-cycle) and is scaled by ``alpha``.

    A fixed symmetric linear map of r, and positive definite: each level's cycle B satisfies
    0 < lambda(B A) <= 1 when omega < 2 / lambda_max(D^-1 A) (lambda_max <= 2 for these
    diagonally dominant matrices), so the scaled coarse step stays a contraction for
    alpha < 2. alpha > 1 makes up for the piecewise-constant prolongation, which on its own
    corrects smooth errors by about half per level."""
    if not levels:
        # the dense product in the inverse's precision (float32 in a kept level: half the bytes
        # per CG iteration); it only steers CG: M stays symmetric positive definite (D^-1
        # dominates the rounding) and the solve converges to its tolerance in r's precision
        return (inverse @ r.astype(inverse.dtype)).astype(r.dtype)
    lv = levels[0]
    d = lv.coef[:, 4]
    inv_d = jnp.where(d > 0, omega / jnp.where(d > 0, d, 1.0), 0.0)
    n_coarse = inverse.shape[0] if len(levels) == 1 else levels[1].coef.shape[0]
    x = inv_d * r
    for _ in range(sweeps - 1):
        x = x + inv_d * (r - lv.matvec(x))
    res = _restrict(lv, r - lv.matvec(x), n_coarse)
    sub = levels[1:]
    e = v_cycle(sub, inverse, res, omega, sweeps, gamma, alpha)
    for _ in range(gamma - 1 if sub else 0):
        e = e + v_cycle(sub, inverse, res - sub[0].matvec(e), omega, sweeps, gamma, alpha)
    x = x + alpha * _prolong(lv, e)
    for _ in range(sweeps):
        x = x + inv_d * (r - lv.matvec(x))
    return x


def multilevel(system: PPESystem, agg: jax.Array, levels: tuple, inverse: jax.Array,
               additive: bool = True, omega: float = 2.0 / 3.0, sweeps: int = 1, gamma: int = 2,
               alpha: float = 1.5):
    """:func:`two_level` with the coarse problem on cells of about the Laplacian radius solved
    approximately by one multigrid cycle (:func:`v_cycle`, by default a W-cycle over-corrected by
    1.5) instead of exactly: the coarse problem grows with N while its solve costs O(cells), and
    the CG iterations stay near those of the exact solve (dam break, cold start: 38 / 40 at 56k /
    214k particles against 35 for an exact solve at 4k; ``benchmarks/README.md``). Without
    ``levels`` it is :func:`two_level`: ``inverse`` inverts the aggregates' matrix.

    Args:
      agg: (R,) level-1 cell of each row (C_1 = none); levels, inverse: :func:`grid_hierarchy`.
      additive: M^-1 = D^-1 + P B P^T (no extra matvec); else Jacobi-smoothed multiplicative.
      omega, sweeps, gamma, alpha: the cycle's Jacobi damping, sweeps, recursion and
        over-correction (:func:`v_cycle`; omega also damps the fine Jacobi of the
        multiplicative form).
    """
    n1 = levels[0].coef.shape[0] if levels else inverse.shape[0]
    dtype = inverse.dtype

    def coarse(r):
        rc = jax.ops.segment_sum(r, agg, n1 + 1)[:n1].astype(dtype)
        y = v_cycle(levels, inverse, rc, omega, sweeps, gamma, alpha).astype(r.dtype)
        return jnp.concatenate([y, jnp.zeros((1,), y.dtype)])[agg]

    if additive:
        inv_full = 1.0 / system.diag
        return lambda r: inv_full * r + coarse(r)
    inv_d = omega / system.diag

    def apply(r):
        z = inv_d * r
        z = z + coarse(r - system.matvec(z))
        return z + inv_d * (r - system.matvec(z))

    return apply


def solve(system: PPESystem, x0: jax.Array, tol: float, maxiter: int, precond=None):
    """Solve A p = b; differentiable by the adjoint solve (A is symmetric).

    Args:
      system: the PPE of this step.
      x0: (R,) warm start (the previous pressure of the system's rows), Pa; carries no
        gradient.
      tol: relative residual at which to stop. Gradients are as accurate as this tolerance.
      maxiter: iteration limit.
      precond: r -> M^-1 r (default Jacobi). It only steers the iteration: no gradient flows
        through it.

    Returns:
      (p (R,), iterations, relative_residual).
    """
    x0 = jax.lax.stop_gradient(jnp.where(system.inner, x0, 0.0))
    if precond is None:
        precond = jacobi(jax.lax.stop_gradient(system))

    def _solve(matvec, b):
        x, k, res = pcg(matvec, b, x0, precond, tol, maxiter)
        return x, (k, res)

    def _solve_adjoint(matvec, b):  # cold start: the adjoint rhs is unrelated to x0
        x, k, res = pcg(matvec, b, jnp.zeros_like(b), precond, tol, maxiter)
        return x, (k, res)

    p, (k, res) = jax.lax.custom_linear_solve(
        system.matvec, system.rhs, _solve, _solve_adjoint, symmetric=True, has_aux=True)
    return p, k, res
