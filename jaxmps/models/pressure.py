"""Pressure models: strategies that define the PPE source, surface test and pressure gradient.

Every model implements one contract, :class:`PressureModel`; the solver step
(:mod:`jaxmps.solver`) never branches on the model's name. A model decides

- ``surface(ctx)``: which PPE members are free-surface (Dirichlet p = 0) rows;
- ``source(ctx)``: the right-hand side b_i of the sign-flipped PPE (1/s^2);
- ``diag_scale(ctx)``: the multiplier of sum_j c_ij on the PPE diagonal;
- ``pressure_gradient(ctx, p)``: the (N, dim) pressure gradient used in the corrector, Pa/m;
- ``defaults``: model-specific defaults of shared :class:`~jaxmps.params.Params` leaves.

Models are stateless, hashable singletons (a static argument of the compiled step); every
coefficient they read is a traced leaf of ``ctx.prm``.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from jaxmps.core.config import Density, StaticConfig
from jaxmps.core.params import Params
from jaxmps.core.strategy import Strategy
from jaxmps.numerics import operators as ops
from jaxmps.numerics.shifting import concentration_gradient


@dataclasses.dataclass
class StepContext:
    """What a pressure model may read during one step (trace-time container, not a pytree).

    Attributes:
      cfg, prm: static configuration and traced parameters.
      pnd: (N,) n^k at the start of the step; pnd_prev: (N,) n^{k-1}.
      pairs: neighbour geometry at the predicted positions r* on the near table
        (:func:`jaxmps.neighbors.near_view`: every pair within re_near, K_near columns), with
        rows for the first R = ``cfg.rows`` slots (per-slot fields are (N,)).
      w_pnd, w_grad: (R, K_near) weights at r* on that table (PND: all kinds; gradient: PPE
        members only).
      w_lap: (R, K) Laplacian weights at r* on the full table (PPE members only): the PPE's,
        not aligned with ``pairs``.
      n_star: (N,) PND at r*.
      velocity_star: (N, dim) m/s, u* after the explicit step.
      member: (N,) bool, particles that take part in the PPE (fluid, wall, structure).
      density: (N,) the Wendland density at r* (:func:`jaxmps.numerics.operators.wendland_density`
        at re_pnd, all kinds) when the case measures density with ``Density.WENDLAND``, else None.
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
    density: jax.Array | None = None


class PressureModel(Strategy):
    """Base strategy; the defaults are the original MPS (BP) choices."""

    name: str = "base"
    description: str = ""
    defaults: dict[str, float] = {}
    #: defaults that differ in 3D (over ``defaults``; a user's value still wins)
    defaults_3d: dict[str, float] = {}
    clamp_negative: bool = True
    #: whether the source reads the velocity divergence and a density (IP2's family): only then
    #: do ``div_correction`` and the ``density`` measure act
    divergence_source: bool = False
    #: the density measure of the source's PND term (``StaticConfig.density`` unless set)
    density: Density = Density.PND

    def free_surface(self, ctx: StepContext) -> jax.Array:
        """(N,) bool Dirichlet rows: the model's :meth:`surface` test, then, where
        ``surface_spread`` > 0, the neighbour-centroid check of :func:`centroid_check`."""
        return centroid_check(ctx, self.surface(ctx))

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
        """(N, dim) Pa/m, d/n0 sum_j (p_j - phi_i) r_ij w/r^2 over PPE members (dummies take no
        part), with phi_i = p_hat_i + (1 - theta) (p_i - p_hat_i), p_hat_i the neighbourhood
        minimum and theta = ``p_hat_weight`` (written so that theta = 1 gives p_hat_i exactly).

        theta = 1 is Koshizuka et al. (1998): every pair term repels, which keeps particles from
        clustering, but the one-body term theta (p_i - p_hat_i) sum_j r_ij w/r^2 (~ rho g l0 in
        size, zero only on a symmetric neighbourhood) is a dissipative force on a disordered
        arrangement: at dx = 0.01 it takes ~25 % off a solitary wave's height over 2 m
        (``benchmarks/solitary_wave.py``). theta = 0 is the plain, linearly exact p_j - p_i.
        theta is traced (differentiable, vmappable); no gradient flows through p_hat's choice
        of neighbour, only through its value. ``grad_correction`` kappa > 0 then blends in the
        corrective matrix (:func:`corrected_gradient`), which restores the full hydrostatic
        support of free-surface particles and removes most of the damping of gravity waves.

        ``StaticConfig.re_hat`` in (1, re_grad) puts the theta term, p_hat and its one-body
        repulsion, on a kernel of its own radius, d/n0_hat sum_j r_ij w_hat/r^2 (w_hat =
        re_hat l0 / r - 1 over the same neighbour kinds), while the differences p_j - p_i keep
        re_grad. Under hydrostatic compression that repulsion is what buckles a square lattice
        into sliding rows at re_grad 2.1 (:func:`jaxmps.stability.rows_sliding_estimate`: the
        lattice's transverse stiffness turns positive below 1.547 l0); at re_hat 1.5 the still
        tank's leading mode grows at 1.8 /s instead of 29.4 /s (dx 0.01, ``docs/results/``)."""
        theta, cfg = ctx.prm.p_hat_weight, ctx.cfg
        if cfg.hat_kernel is None:
            p_hat = ops.neighbour_min(ctx.w_grad, ctx.pairs.idx, p)
            g = ops.gradient(ctx.pairs, ctx.w_grad, p, cfg.n0_grad,
                             phi_i=p_hat + (1.0 - theta) * (p - p_hat), dim=cfg.dim)
            return corrected_gradient(ctx, g)
        # the same split, sum_j (p_j - p_i) r w / r^2 + theta (p_i - p_hat_i) sum_j r w / r^2,
        # with the one-body term (and p_hat) on the kernel of radius re_hat l0 over the same
        # neighbour kinds
        w_hat = ops.weight(ctx.pairs, cfg.hat_kernel * cfg.l0, ctx.w_grad > 0)
        p_hat = ops.neighbour_min(w_hat, ctx.pairs.idx, p)
        g = ops.gradient(ctx.pairs, ctx.w_grad, p, cfg.n0_grad, dim=cfg.dim)
        # the one-body sum d/n0 sum_j r w / r^2 is the MPS gradient of a unit field
        one = concentration_gradient(ctx.pairs, w_hat, cfg.n0_hat, cfg.dim)
        return corrected_gradient(ctx, g + (theta * (p - p_hat))[:, None] * one)

    def pair_pressure(self, ctx: StepContext, p: jax.Array) -> jax.Array:
        """(N, K) Pa: the antisymmetric pair coefficient c_ij = p_i + p_j of the gradient.

        The gradient splits exactly as d/n0 sum_j c_ij r_ij w/r^2 (antisymmetric pair forces)
        minus d/n0 (p_i + phi_i) sum_j r_ij w/r^2 (a one-body term, ~0 in a full
        neighbourhood). Fluid-structure coupling (:mod:`jaxmps.elastic`) exchanges the pair part,
        so the structure receives exactly what the fluid receives from it, with the sign
        flipped; on a lattice a uniform p gives exactly p per unit face."""
        p_i = ops.row_part(p, ctx.pairs.rows)
        return p_i[:, None] + ops.gather(p, ctx.pairs.idx, masked=True)  # callers weight by w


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


class IP1(PressureModel):
    """Kondo & Koshizuka (2008/2011) three-term relaxed source (docs/method.md).

    The BP deviation (n* - n0) splits exactly by order of time difference, using the stored PND
    history n^{k-1}, n^k and the predicted n*::

        b_i = [a2 (n* - 2 n^k + n^{k-1}) + a1 (n^k - n^{k-1}) + a0 (n^k - n0)] / (n0 dt^2)

    so a0 = a1 = a2 = 1 gives BP's source exactly. The paper's a0, a1, a2 = 0.096, 0.96, 0.96
    make the density-error update over-damped (roots 0.90 and 0.045) instead of dead-beat.
    Surface: n* < beta n0 with beta = 0.8 (0.85 in 3D). Artificial pressure P_a (``p_art`` = 100 Pa) on
    particles with n* >= ``p_art_cutoff`` n0 enters only the gradient, as the symmetric pair term
    (P_a,i + P_a,j): a weak short-range repulsion that stops clustering. (The alternative, an
    offset of p_j against p_hat_i, cancels for a uniform offset and is not used.)
    Collision distance 0.7 l0.

    choices and their alternatives: the surface test uses n* as BP does (n^k is the
    alternative; it lags the motion by a step); P_a is switched by n* (not n^k) for the same
    reason; a0, a1, a2 are traced (``Params``), so the three-term split can be tuned, fitted
    (:mod:`jaxmps.calibration`) or reduced to BP (all 1).
    """

    name = "ip1"
    description = "Kondo-Koshizuka three-term source (a0, a1, a2), artificial pressure, surface n* < 0.8 n0"
    defaults = {"beta": 0.8, "collision_ratio": 0.7}
    #: a flat 3D surface row beside a side wall has n/n0 = 0.79 (the wall counts), the row under
    #: a free surface 0.997: beta = 0.8, the 2D value, flags the first only marginally
    defaults_3d = {"beta": 0.85}

    def source(self, ctx: StepContext) -> jax.Array:
        prm, n0 = ctx.prm, ctx.cfg.n0_pnd
        nk, nkm1 = ctx.pnd, ctx.pnd_prev
        dev = (prm.a2 * (ctx.n_star - 2 * nk + nkm1) + prm.a1 * (nk - nkm1)
               + prm.a0 * (nk - n0))
        return dev / (n0 * prm.dt**2)

    def _artificial_pair(self, ctx: StepContext) -> jax.Array:
        dense = jax.lax.stop_gradient(ctx.n_star) >= ctx.prm.p_art_cutoff * ctx.cfg.n0_pnd
        pa = jnp.where(dense & ctx.member, ctx.prm.p_art, 0.0)
        pa_i = ops.row_part(pa, ctx.pairs.rows)
        return pa_i[:, None] + ops.gather(pa, ctx.pairs.idx, masked=True)  # weighted by w_grad

    def pressure_gradient(self, ctx: StepContext, p: jax.Array) -> jax.Array:
        base = super().pressure_gradient(ctx, p)
        coef = self._artificial_pair(ctx) * ctx.w_grad / ctx.pairs.r**2
        return base + (ctx.cfg.dim / ctx.cfg.n0_grad) * ops.pair_sum(coef, ctx.pairs)

    def pair_pressure(self, ctx: StepContext, p: jax.Array) -> jax.Array:
        """p_i + p_j + P_a,i + P_a,j: the artificial pressure is itself a pair term."""
        return super().pair_pressure(ctx, p) + self._artificial_pair(ctx)


def ip1_rescale(a0: float, a1: float, dt: float, dt_ref: float = 1e-3) -> tuple[float, float]:
    """IP1's a0, a1 tuned at the step ``dt_ref`` (s), moved to the step ``dt`` (s) so that the
    density error relaxes by the same factor per second.

    a0 and a1 act per step. Linearised, the density error e = n - n0 of one particle follows
    e^{k+1} - 2 e^k + e^{k-1} + a1 (e^k - e^{k-1}) + a0 e^k = 0, whose two roots z_1, z_2 of
    z^2 + (a0 + a1 - 2) z + (1 - a1) = 0 are its decay factors per step. The returned pair has
    the roots z_i^(dt / dt_ref): both modes keep their decay per second (the paper's 0.096, 0.96
    at 1e-3 s, roots 0.900 and 0.044, become 0.0407, 0.800 at 5e-4 s). Reused unchanged at half
    the step they relax twice as fast per second: at dx 0.01 the still tank's bulk then moves
    at 67.8 mm/s rms after 1 s at 5e-4 s, 37.5 with the rescaled pair, 25.3 at 1e-3 s
    (``docs/results/pressure_oscillation.md``). a2 weights the current step's own
    prediction (it leaves 1 - a2 of the explicit-force error per step) and is not rescaled. (The
    first-order scaling a1 dt/dt_ref, a0 (dt/dt_ref)^2, a damped oscillator's, keeps only the
    slow root.)

    Args:
      a0, a1: coefficients at ``dt_ref``; the roots must not be real and <= 0 (a dead-beat or
        sign-alternating mode, such as BP's a0 = a1 = 1, has no rate per second to keep).
      dt, dt_ref: the new and the tuned time step, s (> 0).

    Returns:
      (a0, a1) for ``dt``, floats; ``dt == dt_ref`` returns the input.

    Raises:
      ValueError: a step <= 0, or a root real and <= 0.
    """
    import numpy as np  # host-side set-up, not traced

    if not (dt > 0 and dt_ref > 0):
        raise ValueError(f"time steps must be > 0 s, got dt={dt!r}, dt_ref={dt_ref!r}")
    z = np.roots([1.0, a0 + a1 - 2.0, 1.0 - a1]).astype(complex)
    if np.any((np.abs(z.imag) < 1e-12) & (z.real <= 1e-12)):
        raise ValueError(f"a0={a0:g}, a1={a1:g} give the density error a root "
                         f"{z.real[np.argmin(z.real)]:.3g} <= 0 per step (dead-beat or alternating): "
                         "no decay per second to keep across steps; use coefficients with "
                         "positive roots, e.g. the paper's a0=0.096, a1=0.96")
    if dt == dt_ref:
        return float(a0), float(a1)
    zr = z ** (dt / dt_ref)
    a1_new = 1.0 - float(np.real(zr[0] * zr[1]))
    return 2.0 - a1_new - float(np.real(zr[0] + zr[1])), a1_new


class IP2(PressureModel):
    """Tanaka & Masunaga (2010) mixed source (docs/method.md)::

        b_i = -(1/dt) <div u*>_i + gamma (n^k_i - n0) / (n0 dt^2)

    (the divergence-free term with the gradient radius over fluid and walls, plus gamma = 0.01 of
    the PND deviation at step k), the PPE diagonal multiplied by the quasi-compressibility
    c = 1.001 (inner rows only), no Ikeda alpha (alpha = 0), collision distance 0.7 l0. Surface: neighbour count
    N_i < beta N0 with beta = 0.8 (count within the PND radius). The DF term carries the traced
    weight ``df_weight`` (default 1, as in Tanaka & Masunaga; polymps uses 1 - gamma, 1 %
    different at gamma = 0.01: pass ``df_weight=0.99``).

    choices and their alternatives: the PND term uses n^k (polymps' ``pndki``; n* is the
    alternative, which makes the PND term act like BP's source scaled by gamma); the divergence
    uses the gradient radius (polymps) rather than the Laplacian radius.
    """

    name = "ip2"
    description = "Tanaka-Masunaga divergence-free + gamma PND source, diagonal x c, surface N < 0.8 N0"
    # collision distance 0.7 l0 (as IP1): at 0.5 l0 the dam break at dx = 0.01 stopped on a
    # Courant error at the impact (t ~ 0.25 s, a fluid particle driven into the floor) in 4 of 5
    # runs with dt = 4.9e-4 .. 5.1e-4 s or another preconditioner; at 0.7 l0, 5 of 5 ran to 0.6 s
    defaults = {"beta": 0.8, "collision_ratio": 0.7, "alpha": 0.0}
    divergence_source = True
    #: a flat 3D surface row beside a side wall has N/N0 = 0.78 (the wall counts), the row under
    #: a free surface 0.97: beta = 0.8, the 2D value, left most of that row unflagged in a slab
    #: two particles thick (6 of 54 flagged); 0.85 keeps 0.07 and 0.12 of margin
    defaults_3d = {"beta": 0.85}

    def surface(self, ctx: StepContext) -> jax.Array:
        count = ops.neighbour_count(jax.lax.stop_gradient(ctx.w_pnd), ctx.pairs.n)
        return ctx.member & (count < ctx.prm.beta * ctx.cfg.N0)

    def source(self, ctx: StepContext) -> jax.Array:
        """The mixed source; with ``div_correction`` the divergence is the corrected one
        (:func:`jaxmps.numerics.operators.corrected_divergence`), with ``Density.WENDLAND`` the
        PND term reads the Wendland density at r* instead of n^k."""
        prm, cfg = ctx.prm, ctx.cfg
        if cfg.div_correction:
            div = ops.corrected_divergence(_corrective_matrix(ctx), ctx.pairs, ctx.w_grad,
                                           ctx.velocity_star, cfg.n0_grad, prm.div_correction,
                                           cfg.dim)
        else:
            div = ops.divergence(ctx.pairs, ctx.w_grad, ctx.velocity_star, cfg.n0_grad, cfg.dim)
        if ctx.density is None:
            dens, d0 = ctx.pnd, cfg.n0_pnd
        else:
            dens, d0 = ctx.density, cfg.n0_density
        return -prm.df_weight * div / prm.dt + prm.gamma * (dens - d0) / (d0 * prm.dt**2)

    def diag_scale(self, ctx: StepContext):
        return ctx.prm.c


class QMPS(IP2):
    """Quiet MPS, the default model: IP2's source and surface test with the stabilisers that
    leave a lattice at rest and any linear velocity field alone, chosen by their still-water,
    dam-break and wave measurements (``docs/results/quiet_model.md``).

    - the corrective-matrix pressure gradient (``grad_correction`` = 1; the corrective matrix of
      Khayyer & Gotoh's corrected MPS): a free-surface particle feels the full hydrostatic slope
      instead of about half of it;
    - half the neighbourhood-minimum term (``p_hat_weight`` theta = 0.5): theta = 1 (Koshizuka
      et al. 1998) is a one-body repulsion of about rho g l0 per pair that buckles the lattice
      under hydrostatic compression; theta <= 0.25 lets the still tank cluster and break up;
    - the consistent velocity filter (``velocity_filter`` = 0.2 per step,
      :mod:`jaxmps.numerics.filtering`): removes particle-scale velocity noise, zero on linear
      fields, momentum-conserving;
    - the neighbour-centroid check and cone scan of the surface flag (``surface_spread`` = 0.2,
      ``surface_scan`` = 2.0; :func:`centroid_check`): no interior particle becomes a p = 0 hole;
    - a source that conserves volume when the lattice changes shape: the corrected divergence
      (``div_correction`` = 1) and the Wendland density in the gamma term
      (:attr:`Density.WENDLAND`). A quiet flow deforms its lattice with the fluid (under a
      solitary-wave crest the columns narrow by h / (h + H) and stretch by as much), and there
      the plain divergence and the PND both read a compression that is not there; the pressure
      solve then dilates the crest, and the wave ran 13 % fast and 14 % low at dx 0.02
      (``docs/results/quiet_model.md``).

    Particle shifting stays off (it took 5-10 % off a standing wave over three periods) and
    collisions act from IP2's 0.7 l0 (from 0.95 l0 they quieted the tank but took 19 % off a
    0.02 m solitary wave: the lattice under a crest is squeezed horizontally by H / (h + H)).
    Every coefficient is a traced ``Params`` leaf, differentiable and vmappable (the density
    measure is a static choice of the case); each stabiliser is switched off by its study value
    (``grad_correction=0``, ``div_correction=0``, ``p_hat_weight=1``, ``velocity_filter=0``,
    ``surface_spread=0``, ``density=pnd``).
    """

    name = "qmps"
    description = ("quiet MPS (default): IP2 source with the corrected divergence and a Wendland "
                   "density, corrected gradient, theta = 0.5, consistent velocity filter, "
                   "centroid-checked surface")
    defaults = {**IP2.defaults, "grad_correction": 1.0, "div_correction": 1.0, "p_hat_weight": 0.5,
                "velocity_filter": 0.2, "surface_spread": 0.2, "surface_scan": 2.0}
    density = Density.WENDLAND
    #: the centroid check keeps interior dips off the surface, so the 3D count test can sit
    #: higher than IP2's: in a slab two particles thick 50 / 42 / 20 of the 2D run's 54 / 56 / 40
    #: surface particles flagged at 0.05 / 0.1 / 0.15 s (IP2's 0.85: 48 / 36 / 8)
    defaults_3d = {"beta": 0.9}


def corrected_gradient(ctx: StepContext, g: jax.Array) -> jax.Array:
    """``g`` with the corrective matrix blended in by ``grad_correction`` (kappa; 0 = off).

    kappa > 0: g + kappa (C_i^-1 g - g), C_i = d/n0 sum_j w r_ij r_ij^T / r^2 over the gradient's
    neighbours (:func:`jaxmps.operators.corrective_matrix`; the corrective matrix of Khayyer &
    Gotoh's corrected MPS). At a free-surface particle the truncated
    neighbourhood gives C_zz ~ 1/2: the plain gradient carries half the hydrostatic slope, the
    surface row sinks into the one below and the still water fills with velocity noise
    (``benchmarks/standing_wave.py``). Compiled in only for a case built with kappa > 0
    (``StaticConfig.grad_correction``; a ``lax.cond`` would compile both branches into every
    step, +25 % compile time): :func:`jaxmps.validation.check_compiled` refuses kappa > 0
    on other cases."""
    if not ctx.cfg.grad_correction:
        return g
    return ops.corrected(_corrective_matrix(ctx), g, ctx.prm.grad_correction)


def _corrective_matrix(ctx: StepContext) -> jax.Array:
    """(N, dim, dim) C_i over the gradient's neighbours (:func:`jaxmps.operators.corrective_matrix`)."""
    return ops.corrective_matrix(ctx.pairs, ctx.w_grad, ctx.cfg.n0_grad, ctx.cfg.dim)


def correction_map(ctx: StepContext) -> jax.Array | None:
    """(N, dim, dim) the linear map M_i of :func:`corrected_gradient`, corrected_gradient(ctx, g)_i
    = M_i g_i (dimensionless; columns M_i e_x, M_i e_z), or None when the case is built without
    the correction (M_i = I). The fluid-structure coupling applies it to each pair force, so that
    a structure receives what the fluid's corrected gradient takes from it."""
    if not ctx.cfg.grad_correction:
        return None
    C = _corrective_matrix(ctx)  # once for every column
    d = ctx.cfg.dim
    unit = jnp.eye(d, dtype=C.dtype)
    cols = [ops.corrected(C, jnp.broadcast_to(unit[a], (C.shape[0], d)), ctx.prm.grad_correction)
            for a in range(d)]
    return jnp.stack(cols, axis=-1)


def centroid_check(ctx: StepContext, flagged: jax.Array) -> jax.Array:
    """(N,) bool: ``flagged`` particles confirmed as free surface by the balance of their
    neighbourhood, the neighbour-centroid test of Khayyer, Gotoh & Shao (2009), and, where
    ``surface_scan`` > 0, a cone scan along the outward normal.

    The centroid offset of particle i is o_i = sum_j w_ij r_ij / sum_j w_ij (m), over every
    neighbour of any kind within the PND radius (walls and dummies complete it, so a particle
    resting on a wall is balanced). A flagged particle stays surface if |o_i| exceeds
    ``surface_spread`` l0 or it has no neighbour. An interior particle whose number density or
    count dips in a disordered patch is balanced (offset ~0.05-0.1 l0) and becomes an inner PPE
    row instead of a spurious p = 0 hole; at the flat surface of a lattice the offset is
    0.49 l0 (re = 2.1 l0). Khayyer et al. use 0.2 l0. ``surface_spread = 0``, the default, keeps
    every flag (the study's rules) and skips the computation.

    The cone scan catches what the offset cannot: a particle one row below a stretched or
    disordered surface layer (the top of the falling column, the run-up along a wall) whose
    offset exceeds 0.2 l0 although a neighbour sits right above it. With n_i = -o_i / |o_i| the
    outward normal and r_s = ``surface_scan`` l0, a neighbour j (any kind) inside the cone of
    half-angle 45 degrees about n_i, r_ij . n_i > |r_ij| / sqrt(2) with |r_ij| < r_s, makes i
    interior. This is the cone test of the geometric surface detectors (Marrone et al. 2010
    scan an umbrella of that aperture; Liu et al. 2022 scan cones in every direction), applied
    along the one direction the centroid gives. On a flat lattice surface no neighbour is in the
    cone (the nearest lie at 90 degrees to n_i); one row below, the particle above is on its axis.
    A flagged particle thus always has an empty 90-degree cone of radius r_s: one with a
    neighbour in every 45-degree sector within r_s (``analysis.covered``, the audit of the
    comparison, at r_s = 2.1 l0) cannot be flagged. Only neighbours within the PND radius are
    scanned, so r_s <= re_pnd; ``surface_scan = 0``, the default, skips the scan.

    The alternative documented in docs/method.md, MPS-Basic's unweighted per-axis test
    |sum_j r_ij| > l0, was measured and not kept: on the study's dam break (IP2, dx 0.02) the
    interior particles it should clear have a median |sum_j r_ij| of 1.4 l0, so it removed one
    misflag in thirteen. The checks are discrete: no gradient flows through them."""
    def check(_):
        w = jax.lax.stop_gradient(ctx.w_pnd)
        rc = [jax.lax.stop_gradient(d) for d in ctx.pairs.rc]
        # on the table's rows; a slot without a row (a dummy) has no neighbour: kept as flagged
        wsum = jnp.sum(w, axis=1)
        o = [jnp.sum(w * d, axis=1) for d in rc]  # wsum * o_i, component by component
        offset2 = sum(oc * oc for oc in o)
        thr = ctx.prm.surface_spread * ctx.cfg.l0 * wsum  # w >= 0: |offset| > s l0 without a division
        keep = flagged & ops.to_slots((offset2 > thr * thr) | (wsum <= 0), ctx.pairs.n, True)

        def scan(keep):
            rs = ctx.prm.surface_scan * ctx.cfg.l0
            r = jax.lax.stop_gradient(ctx.pairs.r)
            norm = jnp.sqrt(offset2)[:, None]  # |wsum o_i|
            # r_ij . n_i |wsum o_i| = -r_ij . (wsum o_i): compare without dividing by |o_i|
            along = -sum(d * oc[:, None] for d, oc in zip(rc, o))
            inside = (w > 0) & (r < rs) & (along > r * norm * (1.0 / jnp.sqrt(2.0)))
            return keep & ~ops.to_slots(jnp.any(inside, axis=1), ctx.pairs.n, False)

        return jax.lax.cond(jax.lax.stop_gradient(ctx.prm.surface_scan) > 0, scan,
                            lambda k: k, keep)

    return jax.lax.cond(jax.lax.stop_gradient(ctx.prm.surface_spread) > 0, check,
                        lambda _: flagged, None)


MODELS: dict[str, PressureModel] = {m.name: m for m in (QMPS(), BP(), IP1(), IP2())}


def get_model(name: str) -> PressureModel:
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown pressure model {name!r}; valid: {', '.join(MODELS)}") from None
