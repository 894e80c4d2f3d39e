"""Fluid-structure coupling strategies: how the fluid's pressure load reaches the structure.

Both strategies see the same pair forces of the fluid on its structure neighbours (computed by
:func:`jaxmps.solid.elastic.fluid_load`); they differ in what the structure particles receive:

- :class:`Conservative`: each pair force, summed onto the structure particle of the pair, so
  that the structure receives exactly what the fluid receives from it with the sign flipped
  (Newton's third law pair by pair; Fw = Fs to round-off).
- :class:`Study`: each structure particle with a fluid neighbour takes -V <grad p> at its own
  position (the pressure model's gradient), as the 2009 study's MPS did; the Fw != Fs imbalance the
  study reports follows from it.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxmps.core.strategy import Strategy
from jaxmps.numerics import operators as ops


class Coupling(Strategy):
    """Base strategy: ``structure_force`` maps the fluid's pair forces to forces on the slots."""

    name: str = "base"

    def structure_force(self, ctx, fx, fz, grad_p, fluid, structure) -> jax.Array:
        """(N, 2) N/m force on every slot (0 off the structure).

        Args:
          ctx: the step's StepContext (near pairs and weights at r*).
          fx, fz: (R, K_near) pair forces of fluid row i on structure neighbour j, N/m.
          grad_p: (N, 2) Pa/m, the pressure model's gradient at every slot.
          fluid, structure: (N,) bool masks (structure = PPE-member structure particles).
        """
        raise NotImplementedError


class Conservative(Coupling):
    name = "conservative"

    def structure_force(self, ctx, fx, fz, grad_p, fluid, structure):
        n = fluid.shape[0]
        flat = ctx.pairs.idx.reshape(-1)
        return jnp.stack([jax.ops.segment_sum(fx.reshape(-1), flat, num_segments=n + 1)[:n],
                          jax.ops.segment_sum(fz.reshape(-1), flat, num_segments=n + 1)[:n]],
                         axis=1)


class Study(Coupling):
    name = "study"

    def structure_force(self, ctx, fx, fz, grad_p, fluid, structure):
        n, idx = fluid.shape[0], ctx.pairs.idx
        vol = ctx.cfg.l0**ctx.cfg.dim
        wet = structure & ops.to_slots(
            jnp.sum(ops.gather(fluid, idx, False) & (ctx.w_grad > 0), axis=1) > 0, n, False)
        return jnp.where(wet[:, None], -vol * grad_p, 0.0)


#: the couplings by name
COUPLINGS: dict[str, Coupling] = {c.name: c for c in (Conservative(), Study())}


def get_coupling(name: str) -> Coupling:
    """The coupling strategy called ``name``; ValueError naming the valid ones otherwise."""
    if name not in COUPLINGS:
        raise ValueError(f"unknown coupling {name!r}; valid: {', '.join(COUPLINGS)}")
    return COUPLINGS[name]
