"""The PPE of one step as a matrix-free symmetric positive-definite operator over the table's rows."""
from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from jaxmps.numerics.neighbors import pack_rows
from jaxmps.numerics.operators import gather

if TYPE_CHECKING:
    pass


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
