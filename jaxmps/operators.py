"""The MPS differential operators of Koshizuka & Oka (1996) on a dense neighbour table.

All operators act on a :class:`Pairs` view of the neighbour table: for each particle i and each
of its K table slots, the neighbour index j, the offset r_ij = r_j - r_i and the distance r.
Every sum is ``sum_j (...) * w(r_ij)``; the weight vanishes outside the operator's radius and in
padding slots, so one table serves all radii. ``mask_j`` selects which neighbour kinds take part
(for example: dummies count in the PND but not in the gradient). Formulas: ``method.md`` §1.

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

from .state import NeighborList


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Pairs:
    """Geometry of the neighbour table at one set of positions.

    Attributes:
      idx: (N, K) int32 neighbour index (padding = N).
      rij: (N, K, 2) m, r_j - r_i (zero in padding slots).
      r: (N, K) m, |r_ij| (1 in padding slots, to keep divisions finite).
      valid: (N, K) bool, slot holds a real, active neighbour.
    """

    idx: jax.Array
    rij: jax.Array
    r: jax.Array
    valid: jax.Array


def gather(values: jax.Array, idx: jax.Array, fill=0) -> jax.Array:
    """values[idx] with padding index N mapped to ``fill``; (N,) or (N, c) -> (N, K) or (N, K, c).

    Vector fields are gathered one component at a time: XLA's CPU gather of short rows is
    several times slower than c scalar gathers (measured: 5.7 ms vs 0.7 ms for (4428, 144, 2)).
    """
    if values.ndim == 2:
        return jnp.stack([jnp.take(values[:, c], idx, mode="fill", fill_value=fill)
                          for c in range(values.shape[1])], axis=-1)
    return jnp.take(values, idx, axis=0, mode="fill", fill_value=fill)


def make_pairs(position: jax.Array, nbr: NeighborList, active: jax.Array) -> Pairs:
    """Offsets and distances of the table's pairs at ``position`` (differentiable in position)."""
    valid = (nbr.idx < position.shape[0]) & gather(active, nbr.idx, False) & active[:, None]
    rij = gather(position, nbr.idx) - position[:, None, :]
    rij = jnp.where(valid[..., None], rij, 0.0)
    r2 = jnp.sum(rij * rij, axis=-1)
    # Coincident particles would make w singular; keep r > 0 (the collision model separates them).
    r = jnp.sqrt(jnp.where(valid, jnp.maximum(r2, 1e-24), 1.0))
    return Pairs(idx=nbr.idx, rij=rij, r=r, valid=valid)


def weight(pairs: Pairs, re: float, mask_j: jax.Array | None = None) -> jax.Array:
    """(N, K) MPS weight w(r) = re/r - 1 inside radius ``re`` (m), zero elsewhere.

    Args:
      re: operator radius in metres.
      mask_j: optional (N,) bool, which particles may act as neighbours j.
    """
    inside = pairs.valid & (pairs.r < re)
    if mask_j is not None:
        inside = inside & gather(mask_j, pairs.idx, False)
    return jnp.where(inside, re / pairs.r - 1.0, 0.0)


def number_density(w: jax.Array) -> jax.Array:
    """(N,) particle number density n_i = sum_j w_ij (dimensionless)."""
    return jnp.sum(w, axis=1)


def neighbour_count(w: jax.Array) -> jax.Array:
    """(N,) number of neighbours with nonzero weight (the IP2 surface test uses it)."""
    return jnp.sum(w > 0, axis=1)


def gradient(pairs: Pairs, w: jax.Array, phi: jax.Array, n0: float,
             phi_i: jax.Array | None = None, dim: int = 2) -> jax.Array:
    """(N, 2) MPS gradient d/n0 sum_j (phi_j - phi_i) r_ij w_ij / r^2.

    Args:
      w: (N, K) weights at the gradient radius (already masked to the kinds that take part).
      phi: (N,) field.
      phi_i: (N,) value subtracted for particle i; default ``phi`` itself. The pressure gradient
        passes the neighbourhood minimum p_hat (Koshizuka et al. 1998) so every term repels.
    """
    phi_i = phi if phi_i is None else phi_i
    diff = gather(phi, pairs.idx) - phi_i[:, None]
    coef = diff * w / pairs.r**2
    return (dim / n0) * jnp.sum(coef[..., None] * pairs.rij, axis=1)


def laplacian(pairs: Pairs, w: jax.Array, phi: jax.Array, n0: float, lam: float,
              dim: int = 2) -> jax.Array:
    """MPS Laplacian 2d/(lambda n0) sum_j (phi_j - phi_i) w_ij of a (N,) or (N, c) field.

    Args:
      w: (N, K) weights at the Laplacian radius.
      lam: lattice lambda, m^2.
    """
    diff = gather(phi, pairs.idx) - phi[:, None]
    wb = w if phi.ndim == 1 else w[..., None]
    return (2 * dim / (lam * n0)) * jnp.sum(diff * wb, axis=1)


def divergence(pairs: Pairs, w: jax.Array, u: jax.Array, n0: float, dim: int = 2) -> jax.Array:
    """(N,) MPS divergence d/n0 sum_j (u_j - u_i) . r_ij w_ij / r^2 of a (N, 2) field."""
    du = gather(u, pairs.idx) - u[:, None, :]
    return (dim / n0) * jnp.sum(jnp.sum(du * pairs.rij, axis=-1) * w / pairs.r**2, axis=1)


def neighbour_min(w: jax.Array, idx: jax.Array, phi: jax.Array) -> jax.Array:
    """(N,) min(phi_i, min over neighbours with w > 0 of phi_j)."""
    pj = jnp.where(w > 0, gather(phi, idx), jnp.inf)
    return jnp.minimum(phi, jnp.min(pj, axis=1))
