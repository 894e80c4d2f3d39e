"""The MPS differential operators of Koshizuka & Oka (1996) on a dense neighbour table.

All operators act on a :class:`Pairs` view of the neighbour table: for each particle i and each
of its K table slots, the neighbour index j, the offset r_ij = r_j - r_i and the distance r.
The table has rows for the first R of the N slots (``StaticConfig.rows``; the trailing dummies
only act as neighbours j): fields are (N,) arrays, tables (R, K), and every operator returns
(N,) results, zero in the slots without a row (:func:`to_slots`).
Every sum is ``sum_j (...) * w(r_ij)``; the weight vanishes outside the operator's radius and in
padding slots, so one table serves all radii. ``mask_j`` selects which neighbour kinds take part
(for example: dummies count in the PND but not in the gradient). Formulas: docs/method.md

- weight        w(r) = r_e / r - 1 for 0 < r < r_e, else 0                       (eq. 7)
- number density n_i = sum_j w_ij                                                (eq. 8)
- gradient      <grad phi>_i = d/n0 sum_j (phi_j - phi_i) r_ij w_ij / r^2        (eq. 4)
- Laplacian     <lap phi>_i  = 2d/(lambda n0) sum_j (phi_j - phi_i) w_ij         (eq. 5)
- divergence    <div u>_i    = d/n0 sum_j (u_j - u_i) . r_ij w_ij / r^2          (eq. 6)
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from jaxmps.core.config import wendland
from jaxmps.core.state import NeighborList


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Pairs:
    """Geometry of the neighbour table at one set of positions.

    The offset is kept one component at a time: every vector sum over neighbours is then an
    (N, K) -> (N,) reduction along the table's minor axis. XLA's CPU reduction of an (N, K, 2)
    array over its middle axis costs ~4x more (measured: the pressure-gradient sum 1.9 ms ->
    0.4 ms at N = 4428, K = 48).

    Attributes:
      idx: (R, K) int32 neighbour index (padding = N), rows of the first R slots.
      rc: tuple of ``dim`` (R, K) arrays, m: the components of r_ij = r_j - r_i (zero in
        padding slots).
      r: (R, K) m, |r_ij| (1 in padding slots, to keep divisions finite).
      valid: (R, K) bool, slot holds a real, active neighbour.
      n: number of particle slots N (static), the length of the fields the results fill.
    """

    idx: jax.Array
    rc: tuple
    r: jax.Array
    valid: jax.Array
    n: int = dataclasses.field(default=None, metadata=dict(static=True))

    @property
    def rows(self) -> int:
        """R, the number of slots with a row."""
        return self.idx.shape[0]


def row_part(values: jax.Array, rows: int) -> jax.Array:
    """The first ``rows`` entries of a per-slot array, (N, ...) -> (R, ...): the i side of a
    pair expression."""
    return values if values.shape[0] == rows else values[:rows]


def to_slots(values: jax.Array, n: int | None, fill=0) -> jax.Array:
    """A per-row result (R, ...) as a per-slot array (N, ...), ``fill`` in the slots from R on
    (the dummies without a row); unchanged when ``n`` is None or R."""
    if n is None or values.shape[0] == n:
        return values
    pad = [(0, n - values.shape[0])] + [(0, 0)] * (values.ndim - 1)
    return jnp.pad(values, pad, constant_values=fill)


def gather(values: jax.Array, idx: jax.Array, fill=0, masked: bool = False) -> jax.Array:
    """values[idx] with padding index N mapped to ``fill``; (N,) or (N, c) -> (N, K) or (N, K, c).

    ``masked=True``: the caller zeroes every padding slot afterwards (a weight, offset or
    coefficient that is 0 there, or a ``where`` on the slot's validity), so the slot may read any
    finite value: the index is clamped instead (padding reads values[N - 1]), which saves XLA's
    bounds test and select per entry (the PPE matvec on a synthetic table, N = 4428, K = 36, the
    other core busy: 238 -> 178 us, bitwise the same result). A NaN or inf in values[N - 1] then
    spreads to padded slots: it is caught as a non-finite state either way.

    Vector fields are gathered one component at a time: XLA's CPU gather of short rows is
    several times slower than c scalar gathers (measured: 5.7 ms vs 0.7 ms for (4428, 144, 2)).
    """
    def one(v):
        if masked:
            return jnp.take(v, idx, axis=0, mode="clip")
        return jnp.take(v, idx, axis=0, mode="fill", fill_value=fill)

    if values.ndim == 2:
        return jnp.stack([one(values[:, c]) for c in range(values.shape[1])], axis=-1)
    return one(values)


def make_pairs(position: jax.Array, nbr: NeighborList, active: jax.Array,
               valid: jax.Array | None = None) -> Pairs:
    """Offsets and distances of the table's pairs at ``position`` (differentiable in position).

    ``valid``: the (N, K) mask of an earlier ``make_pairs`` with the same table and ``active``
    (it does not depend on positions), to skip its gather; for a table that lists active
    particles only (the solver's, :func:`jaxmps.neighbors.drop_inactive`) it is ``idx < N``."""
    n, m = position.shape[0], nbr.idx.shape[0]
    if valid is None:
        valid = (nbr.idx < n) & gather(active, nbr.idx, False) & active[:m, None]
    rc = tuple(jnp.where(valid, gather(position[:, c], nbr.idx, masked=True) - position[:m, c:c + 1], 0.0)
               for c in range(position.shape[1]))
    r2 = sum(d * d for d in rc)
    # Coincident particles would make w singular; keep r > 0 (the collision model separates them).
    r = jnp.sqrt(jnp.where(valid, jnp.maximum(r2, 1e-24), 1.0))
    return Pairs(idx=nbr.idx, rc=rc, r=r, valid=valid, n=n)


def pair_sum(coef: jax.Array, pairs: Pairs) -> jax.Array:
    """(N, dim) sum_j coef_ij r_ij for (R, K) coefficients, one component at a time."""
    return to_slots(jnp.stack([jnp.sum(coef * d, axis=1) for d in pairs.rc], axis=1), pairs.n)


def weight(pairs: Pairs, re: float, mask_j: jax.Array | None = None) -> jax.Array:
    """(N, K) MPS weight w(r) = re/r - 1 inside radius ``re`` (m), zero elsewhere.

    Args:
      re: operator radius in metres.
      mask_j: optional (N,) bool, which particles may act as neighbours j, or that mask already
        gathered onto the table, (N, K) (:func:`neighbour_mask`; saves a gather per call).
        ``pairs.valid`` already excludes inactive neighbours.
    """
    inside = pairs.valid & (pairs.r < re)
    if mask_j is not None:
        inside = inside & (mask_j if mask_j.ndim == 2 else gather(mask_j, pairs.idx, False))
    return jnp.where(inside, re / pairs.r - 1.0, 0.0)


def neighbour_mask(mask: jax.Array, pairs: Pairs) -> jax.Array:
    """(N, K) bool: ``mask`` (N,) of each table slot's neighbour j (False in padding slots)."""
    return gather(mask, pairs.idx, False)


def number_density(w: jax.Array, n: int | None = None) -> jax.Array:
    """(N,) particle number density n_i = sum_j w_ij (dimensionless) of (R, K) weights, 0 in
    the slots without a row (``n`` = N; None: the (R,) rows)."""
    return to_slots(jnp.sum(w, axis=1), n)


def wendland_density(pairs: Pairs, re: float) -> jax.Array:
    """(N,) sum_j W(r_ij / re) of the Wendland C2 kernel (:func:`jaxmps.core.config.wendland`)
    over every active neighbour within ``re`` (m); divided by its lattice sum
    (``StaticConfig.n0_density``) it is 1 on the initial lattice, and unlike the number density
    it barely reads a change of the lattice's shape as a change of volume."""
    q = jnp.where(pairs.valid & (pairs.r < re), pairs.r / re, 1.0)
    return to_slots(jnp.sum(wendland(q), axis=1), pairs.n)


def neighbour_count(w: jax.Array, n: int | None = None) -> jax.Array:
    """(N,) number of neighbours with nonzero weight (the IP2 surface test uses it); ``n`` as
    in :func:`number_density`."""
    return to_slots(jnp.sum(w > 0, axis=1), n)


def gradient(pairs: Pairs, w: jax.Array, phi: jax.Array, n0: float,
             phi_i: jax.Array | None = None, dim: int = 2) -> jax.Array:
    """(N, dim) MPS gradient d/n0 sum_j (phi_j - phi_i) r_ij w_ij / r^2.

    Args:
      w: (N, K) weights at the gradient radius (already masked to the kinds that take part).
      phi: (N,) field.
      phi_i: (N,) value subtracted for particle i; default ``phi`` itself. The pressure gradient
        passes the neighbourhood minimum p_hat (Koshizuka et al. 1998) so every term repels.
    """
    phi_i = row_part(phi if phi_i is None else phi_i, pairs.rows)
    diff = gather(phi, pairs.idx, masked=True) - phi_i[:, None]  # w = 0 in padding
    return (dim / n0) * pair_sum(diff * w / pairs.r**2, pairs)


def corrective_matrix(pairs: Pairs, w: jax.Array, n0: float, dim: int = 2) -> jax.Array:
    """(N, dim, dim) C_i = d/n0 sum_j w_ij r_ij r_ij^T / r^2 (dimensionless).

    The identity on a full lattice neighbourhood; its inverse makes the MPS gradient exact for
    linear fields on any neighbourhood (:func:`corrected`), e.g. on the truncated one of a
    free-surface particle, where C_zz ~ 1/2 and the plain gradient reads half the slope."""
    c = dim / n0 * w / pairs.r**2
    return to_slots(jnp.stack([jnp.stack([jnp.sum(c * a * b, axis=1) for b in pairs.rc], axis=-1)
                               for a in pairs.rc], axis=-2), pairs.n)


def adjugate(C: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(adj C (N, d, d), det C (N,)) of (N, d, d) matrices, d = 2 or 3, in closed form (C^-1 =
    adj C / det C; no pivoting, so the gradient through it is smooth)."""
    d = C.shape[-1]
    if d == 2:
        a, b, c, e = C[:, 0, 0], C[:, 0, 1], C[:, 1, 0], C[:, 1, 1]
        adj = jnp.stack([jnp.stack([e, -b], -1), jnp.stack([-c, a], -1)], -2)
        return adj, a * e - b * c
    if d != 3:
        raise ValueError(f"adjugate of {d} x {d} matrices: only 2 and 3")
    # cofactor (i, j) from the cyclic minors; adj = cofactor^T
    cof = [[C[:, (i + 1) % 3, (j + 1) % 3] * C[:, (i + 2) % 3, (j + 2) % 3]
            - C[:, (i + 1) % 3, (j + 2) % 3] * C[:, (i + 2) % 3, (j + 1) % 3]
            for j in range(3)] for i in range(3)]
    adj = jnp.stack([jnp.stack([cof[j][i] for j in range(3)], -1) for i in range(3)], -2)
    det = sum(C[:, 0, j] * cof[0][j] for j in range(3))
    return adj, det


def corrected(C: jax.Array, g: jax.Array, strength, det_min: float = 0.1) -> jax.Array:
    """(N, dim) g + strength (C^-1 g - g): the corrective-matrix gradient blended in (2D, 3D).

    Where the geometric mean of C's eigenvalues, det(C)^(1/dim), is below sqrt(``det_min``)
    (0.32: too few or coplanar neighbours, a splash pair, a jet tip), C^-1 is ill-conditioned and
    g is kept as it is; in 2D that is det C < ``det_min``. A lattice neighbourhood (2.1 l0) cut
    by one plane (a flat free surface or wall) has det C = 0.43 (2D) / 0.35 (3D), cut by two (an
    edge) 0.18 / 0.12, by three (a 3D corner) 0.041, smallest eigenvalue 0.29: all are
    corrected."""
    if g.shape[1] == 2:  # written out: the 2D results stay bitwise those of the 2D-only code
        a, b, c, d = C[:, 0, 0], C[:, 0, 1], C[:, 1, 0], C[:, 1, 1]
        det = a * d - b * c
        ok = det > det_min
        inv_det = jnp.where(ok, 1.0 / jnp.where(ok, det, 1.0), 0.0)
        gx = (d * g[:, 0] - b * g[:, 1]) * inv_det
        gz = (a * g[:, 1] - c * g[:, 0]) * inv_det
        cg = jnp.stack([gx, gz], axis=1)
    else:
        adj, det = adjugate(C)
        ok = det > det_min ** (C.shape[-1] / 2)
        inv_det = jnp.where(ok, 1.0 / jnp.where(ok, det, 1.0), 0.0)
        cg = sum(adj[:, :, k] * g[:, k:k + 1] for k in range(g.shape[1])) * inv_det[:, None]
    cg = jnp.where(ok[:, None], cg, g)
    return g + strength * (cg - g)


def laplacian(pairs: Pairs, w: jax.Array, phi: jax.Array, n0: float, lam: float,
              dim: int = 2) -> jax.Array:
    """MPS Laplacian 2d/(lambda n0) sum_j (phi_j - phi_i) w_ij of a (N,) or (N, c) field.

    Args:
      w: (N, K) weights at the Laplacian radius.
      lam: lattice lambda, m^2.
    """
    a = 2 * dim / (lam * n0)
    phi_i = row_part(phi, pairs.rows)
    if phi.ndim == 1:
        return to_slots(a * jnp.sum((gather(phi, pairs.idx, masked=True) - phi_i[:, None]) * w,
                                    axis=1), pairs.n)
    return to_slots(a * jnp.stack([jnp.sum((gather(phi[:, c], pairs.idx, masked=True)
                                            - phi_i[:, c:c + 1]) * w, axis=1)
                                   for c in range(phi.shape[1])], axis=1), pairs.n)


def divergence(pairs: Pairs, w: jax.Array, u: jax.Array, n0: float, dim: int = 2) -> jax.Array:
    """(N,) MPS divergence d/n0 sum_j (u_j - u_i) . r_ij w_ij / r^2 of a (N, dim) field."""
    u_i = row_part(u, pairs.rows)
    du_r = sum((gather(u[:, c], pairs.idx, masked=True) - u_i[:, c:c + 1]) * d  # d = 0 in padding
               for c, d in enumerate(pairs.rc))
    return to_slots((dim / n0) * jnp.sum(du_r * w / pairs.r**2, axis=1), pairs.n)


def corrected_divergence(C: jax.Array, pairs: Pairs, w: jax.Array, u: jax.Array, n0: float,
                         strength=1.0, dim: int = 2) -> jax.Array:
    """(N,) the divergence blended towards tr(C_i^-1 <grad u>_i): the trace of the corrected
    gradient (:func:`corrected`) of each component of the (N, dim) field ``u``, exact for linear
    fields on any neighbourhood. :func:`divergence` is the trace of C_i <grad u>_i: on a lattice
    squeezed along x and stretched along z (C = diag(1.36, 0.79) at s = 1.25, re 2.1) it weighs
    du/dx 1.7 times du/dz, and a zero of it is a dilation. ``strength`` 0 is :func:`divergence`."""
    plain = divergence(pairs, w, u, n0, dim)
    full = sum(corrected(C, gradient(pairs, w, u[:, c], n0, dim=dim), 1.0)[:, c] for c in range(dim))
    return plain + strength * (full - plain)


def neighbour_min(w: jax.Array, idx: jax.Array, phi: jax.Array) -> jax.Array:
    """(N,) min(phi_i, min over neighbours with w > 0 of phi_j) for an (R, K) table (phi_i in
    the slots without a row)."""
    pj = jnp.where(w > 0, gather(phi, idx, masked=True), jnp.inf)
    return jnp.minimum(phi, to_slots(jnp.min(pj, axis=1), phi.shape[0], jnp.inf))
