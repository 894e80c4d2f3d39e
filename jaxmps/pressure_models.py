"""Pressure models: strategies that define the PPE source, surface test and pressure gradient.

Every model implements one contract, :class:`PressureModel`; the solver step
(:mod:`jaxmps.solver`) never branches on the model's name. A model decides

- ``surface(ctx)``: which PPE members are free-surface (Dirichlet p = 0) rows;
- ``source(ctx)``: the right-hand side b_i of the sign-flipped PPE (1/s^2);
- ``diag_scale(ctx)``: the multiplier of sum_j c_ij on the PPE diagonal;
- ``pressure_gradient(ctx, p)``: the (N, 2) pressure gradient used in the corrector, Pa/m;
- ``defaults``: model-specific defaults of shared :class:`~jaxmps.params.Params` leaves.

Models are stateless, hashable singletons (a static argument of the compiled step); every
coefficient they read is a traced leaf of ``ctx.prm``.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from . import operators as ops
from .config import StaticConfig
from .params import Params


@dataclasses.dataclass
class StepContext:
    """What a pressure model may read during one step (trace-time container, not a pytree).

    Attributes:
      cfg, prm: static configuration and traced parameters.
      pnd: (N,) n^k at the start of the step; pnd_prev: (N,) n^{k-1}.
      pairs: neighbour geometry at the predicted positions r*.
      w_pnd, w_grad, w_lap: (N, K) weights at r* (PND: all kinds; gradient and Laplacian: PPE
        members only).
      n_star: (N,) PND at r*.
      velocity_star: (N, 2) m/s, u* after the explicit step.
      member: (N,) bool, particles that take part in the PPE (fluid, wall, structure).
    """

    cfg: StaticConfig
    prm: Params
    pnd: jax.Array
    pnd_prev: jax.Array
    pairs: ops.Pairs
    w_pnd: jax.Array
    w_grad: jax.Array
    w_lap: jax.Array
    n_star: jax.Array
    velocity_star: jax.Array
    member: jax.Array


class PressureModel:
    """Base strategy; the defaults are the original MPS (BP) choices."""

    name: str = "base"
    description: str = ""
    defaults: dict[str, float] = {}
    clamp_negative: bool = True

    def surface(self, ctx: StepContext) -> jax.Array:
        """(N,) bool free-surface rows: PND test n*_i < beta n0."""
        # The flag is a discrete decision: no gradient flows through it.
        n_star = jax.lax.stop_gradient(ctx.n_star)
        return ctx.member & (n_star < ctx.prm.beta * ctx.cfg.n0_pnd)

    def source(self, ctx: StepContext) -> jax.Array:
        raise NotImplementedError

    def diag_scale(self, ctx: StepContext) -> Any:
        return 1.0

    def pressure_gradient(self, ctx: StepContext, p: jax.Array) -> jax.Array:
        """(N, 2) Pa/m, d/n0 sum_j (p_j - p_hat_i) r_ij w/r^2 with the neighbourhood minimum
        p_hat_i over PPE members (Koshizuka et al. 1998); dummies take no part."""
        p_hat = ops.neighbour_min(ctx.w_grad, ctx.pairs.idx, p)
        return ops.gradient(ctx.pairs, ctx.w_grad, p, ctx.cfg.n0_grad, phi_i=p_hat,
                            dim=ctx.cfg.dim)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __hash__(self) -> int:
        return hash(type(self))

    def __eq__(self, other) -> bool:
        return type(self) is type(other)


class BP(PressureModel):
    """Original MPS (Koshizuka & Oka 1996): b_i = relax (n*_i - n0) / (n0 dt^2).

    Reads ``beta`` (surface threshold, default 0.97), ``relax`` (gamma_r, default 1), ``alpha``.
    Negative pressures are clamped to zero (``clamp_negative`` in the config overrides).
    """

    name = "bp"
    description = "original MPS: PND source, surface n* < 0.97 n0"
    defaults = {"beta": 0.97, "collision_ratio": 0.5}

    def source(self, ctx: StepContext) -> jax.Array:
        n0 = ctx.cfg.n0_pnd
        return ctx.prm.relax * (ctx.n_star - n0) / (n0 * ctx.prm.dt**2)


MODELS: dict[str, PressureModel] = {m.name: m for m in (BP(),)}


def get_model(name: str) -> PressureModel:
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown pressure model {name!r}; valid: {', '.join(MODELS)}") from None
