"""Particle shifting: a small, velocity-corrected displacement that evens out the particle spacing.

A Fickian shift in the form of Lind, Xu, Stansby & Rogers (2012, J. Comput. Phys. 231:1499) with
the concentration gradient written as the MPS gradient of a unit field::

    grad C_i = d/n0 sum_j r_ij w(r_ij) / r_ij^2            (1/m; zero on a full, regular lattice)
    dr_i     = -A l0^2 grad C_i,   |dr_i| <= cap l0        (m, per step)
    u_i     <- u_i + (dr_i . grad) u_i                     (the velocity field moved with it)

``grad C`` points towards the denser side of a particle's neighbourhood, so the shift moves it
towards the sparser side: clusters spread, voids fill, without the repulsive one-body term of
the p-hat gradient or an artificial pressure. Walls and dummies take part in the sum, so a wall
completes the neighbourhood and does not attract fluid. Free-surface particles are not shifted
(their gradient points into the fluid and would push them out of it; Lind et al. remove the normal
part, which for this gradient is all of it), so the surface keeps its volume.

``A`` is the traced ``shift`` leaf of :class:`~jaxmps.params.Params` (Lind et al.: D = A h^2 with
A ~ 0.5 per step; a few hundredths are enough in MPS, whose lattice is already regular at the
start); the phase is compiled in when the case is built with ``shift > 0``.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxmps.numerics import operators as ops

#: largest shift per step, in units of l0 (a splash particle with a one-sided neighbourhood
#: would otherwise jump)
SHIFT_CAP = 0.05


def concentration_gradient(pairs: ops.Pairs, w: jax.Array, n0: float, dim: int = 2) -> jax.Array:
    """(N, dim) 1/m, d/n0 sum_j r_ij w_ij / r_ij^2: the MPS gradient of a unit field, with the
    i term left out. ``w``: (N, K) weights of the particles that complete the neighbourhood."""
    return (dim / n0) * ops.pair_sum(w / pairs.r**2, pairs)


def shift(pairs: ops.Pairs, w: jax.Array, velocity: jax.Array, movable: jax.Array,
          member_j: jax.Array, coef, l0: float, n0: float, n0_grad: float, re_grad: float,
          dim: int = 2) -> tuple[jax.Array, jax.Array]:
    """The shift of every ``movable`` particle and its velocity correction.

    Args:
      pairs: geometry at the positions to shift (the corrected r^{k+1}).
      w: (N, K) weights at the PND radius over every kind (walls and dummies included).
      velocity: (N, dim) m/s at those positions.
      movable: (N,) bool, particles that may move (fluid, not free surface).
      member_j: (N, K) bool, neighbours whose velocity enters the velocity gradient (fluid and
        wall particles; dummies carry no velocity of the flow).
      coef: A (traced), dimensionless. l0: m. n0, n0_grad: lattice PND at the PND and gradient
        radii. re_grad: gradient radius in units of l0.

    Returns:
      (dr (N, dim) m, du (N, dim) m/s): zero for particles that are not ``movable``.
    """
    grad_c = concentration_gradient(pairs, w, n0, dim)
    dr = -coef * l0**2 * grad_c
    size = jnp.sqrt(jnp.sum(dr * dr, axis=1, keepdims=True) + (1e-12 * l0) ** 2)  # float32-safe
    dr = dr * jnp.minimum(1.0, SHIFT_CAP * l0 / size)
    dr = jnp.where(movable[:, None], dr, 0.0)
    w_g = ops.weight(pairs, re_grad * l0, member_j)
    grad_u = [ops.gradient(pairs, w_g, velocity[:, c], n0_grad, dim=dim) for c in range(dim)]
    du = jnp.stack([jnp.sum(dr * g, axis=1) for g in grad_u], axis=1)
    return dr, du


__all__ = ["SHIFT_CAP", "concentration_gradient", "shift"]
