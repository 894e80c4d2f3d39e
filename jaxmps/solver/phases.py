"""The phases of the semi-implicit MPS step, each a pure function of (state, scratch, cfg, prm).

A phase reads what the earlier phases left in the per-step :class:`Scratch` and returns it
updated; :func:`jaxmps.solver.step.step` is the list of their calls. Prescribed wall motions
(``cfg.motions``) act in :func:`walls_velocity` and :func:`walls_move`, the elastic structure
(``cfg.solid``) in :func:`structure_members` and :func:`structure`: each phase is the identity when
its part is absent, so a case without it compiles the plain step.

Order as in the Koshizuka-lab sample code and MPS-Basic (Duan et al.'s MPS-Basic,
``MPS::stepForward``): neighbours at r^k -> walls' velocity at t^k -> explicit forces ->
predict -> walls move to t^{k+1} -> neighbours at r* -> collisions -> number density ->
surface -> pressure solve -> correct -> structure -> velocity filter -> shifting -> diagnostics.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp

from jaxmps.core.config import Density, OutOfDomain, StaticConfig
from jaxmps.core.params import Params
from jaxmps.core.state import Kind, ParticleState, Status, Surface, set_status
from jaxmps.models import StepContext
from jaxmps.numerics import filtering, neighbors, ppe, shifting
from jaxmps.numerics import operators as ops
from jaxmps.solid import elastic


@dataclasses.dataclass(frozen=True)
class Scratch:
    """Per-step values passed from phase to phase (trace-time container, not a pytree).

    Shapes: N slots, R table rows, K (K_near) table width. ``x``/``u`` are the positions and
    velocities the step works on (m, m/s, (N, dim)): r^k / u^k, then r* / u*, then r^{k+1} / u^{k+1}.
    """

    status: jax.Array                 # () int32 status bits
    fluid: jax.Array                  # (N,) bool active fluid
    member: jax.Array                 # (N,) bool PPE members (fluid, wall, wet structure)
    x: jax.Array
    u: jax.Array
    u_start: jax.Array                # (N, dim) velocity at t^k (walls: their law's velocity)
    nbr: Any = None                   # neighbour table (full radius)
    pairs: Any = None                 # ops.Pairs on the full table
    near_nbr: Any = None              # near view of the table (radius re_near)
    near: Any = None                  # ops.Pairs on the near table
    structure: Any = None             # (N,) bool wet structure particles (PPE members)
    moving: Any = None                # (N,) bool prescribed-motion wall particles
    u_wall: Any = None                # (N, dim) walls' velocity at t^{k+1}
    ctx: Any = None                   # StepContext for the pressure model
    member_near: Any = None           # (R, K_near) bool neighbour j is a member
    free: Any = None                  # (N,) bool Dirichlet (free-surface) rows
    inner: Any = None                 # (N,) bool pressure unknowns
    p: Any = None                     # (N,) pressure, Pa
    iters: Any = None                 # () CG iterations
    res: Any = None                   # () CG relative residual
    coarse: Any = None                # kept coarse level of the preconditioner
    grad_p: Any = None                # (N, dim) pressure gradient, Pa/m
    solid: Any = None                 # SolidState after the step
    solid_velocity: Any = None        # (n_solid_slots, 2) structure particles' velocity
    pnd: Any = None                   # (N,) PND at r^{k+1}
    courant: Any = None               # () max|u| dt / l0
    active: Any = None                # (N,) bool active after the step

    def replace(self, **kw) -> Scratch:
        return dataclasses.replace(self, **kw)


def start(state: ParticleState) -> Scratch:
    """The step's scratch at t^k: fluid and PPE-member masks (structure joins when wet)."""
    fluid = state.active & (state.kind == Kind.FLUID)
    member = state.active & ((state.kind == Kind.FLUID) | (state.kind == Kind.WALL))
    return Scratch(status=state.status, fluid=fluid, member=member, x=state.position,
                   u=state.velocity, u_start=state.velocity, solid=state.solid, coarse=state.coarse,
                   structure=jnp.zeros_like(fluid))


def kind_mask(table, on: ops.Pairs, mask, kinds) -> jax.Array:
    """(R, K) bool ``mask_j`` of ``on``'s pairs: read from the table's stored kinds (``mask`` is
    the slots of ``kinds``) or, for a table without them, gathered."""
    if table.kind is None:
        return ops.neighbour_mask(mask, on)
    return functools.reduce(jnp.logical_or, [table.kind == k for k in kinds])


def member_mask(sc: Scratch, cfg: StaticConfig, table, on: ops.Pairs) -> jax.Array:
    """(R, K) bool: neighbour j is a PPE member (a per-step mask when wet structure joins)."""
    if cfg.solid is not None:
        return ops.neighbour_mask(sc.member, on)
    return kind_mask(table, on, sc.member, (Kind.FLUID, Kind.WALL))


def neighbours_k(state: ParticleState, sc: Scratch, cfg: StaticConfig) -> Scratch:
    """Neighbour table and pair geometry at r^k. The table lists active particles only, so a
    slot is a real neighbour iff its index is below N."""
    with jax.named_scope("neighbours_k"):
        nbr, status = neighbors.update(state.nbr, sc.x, state.active, cfg, sc.status, state.kind)
        pairs = ops.make_pairs(sc.x, nbr, state.active, nbr.idx < state.capacity)
    return sc.replace(nbr=nbr, pairs=pairs, status=status)


def structure_members(state: ParticleState, sc: Scratch, cfg: StaticConfig) -> Scratch:
    """Wet structure particles (within the Laplacian radius of fluid) join the PPE members as
    moving walls; deeper or dry ones only complete the PND, like dummies."""
    if cfg.solid is None:
        return sc
    with jax.named_scope("structure_wet"):
        w_f = ops.weight(sc.pairs, cfg.re_lap * cfg.l0, sc.fluid)
        structure = (state.active & (state.kind == Kind.STRUCTURE)
                     & (ops.neighbour_count(w_f, state.capacity) > 0))
    return sc.replace(structure=structure, member=sc.member | structure)


def walls_velocity(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Moving walls carry their law's velocity U(t^k), so the viscous term sees the moving wall."""
    if not cfg.motions:
        return sc
    with jax.named_scope("walls_velocity"):
        moving, u = jnp.zeros(state.capacity, bool), sc.u
        for motion in cfg.motions:  # static tuple of bodies, not particles
            body = motion.mask(state.capacity) & state.active
            moving = moving | body
            u = jnp.where(body[:, None], motion.velocity(state.time, prm).astype(u.dtype), u)
    return sc.replace(moving=moving, u=u, u_start=u)


def explicit_forces(sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Predictor: u* = u + dt (g + nu lap u), r* = r + dt u* (fluid only)."""
    with jax.named_scope("explicit_forces"):
        w_lap = ops.weight(sc.pairs, cfg.re_lap * cfg.l0, member_mask(sc, cfg, sc.nbr, sc.pairs))
        visc = ops.laplacian(sc.pairs, w_lap, sc.u, cfg.n0_lap, cfg.lam, cfg.dim)
        acc = jnp.where(sc.fluid[:, None], prm.gravity(cfg.dim) + prm.nu * visc, 0.0)
    with jax.named_scope("predict"):
        u_star = sc.u + prm.dt * acc
        x_star = sc.x + prm.dt * jnp.where(sc.fluid[:, None], u_star, 0.0)
    return sc.replace(x=x_star, u=u_star)


def walls_move(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Moving walls placed at X(t^{k+1}) with U(t^{k+1}): the PND at r*, the divergence of u*
    and the collisions see the wall where it will be when the pressure acts."""
    if not cfg.motions:
        return sc
    with jax.named_scope("walls_move"):
        x0, x_star, u_star = state.position, sc.x, sc.u
        t1 = state.time + prm.dt
        for motion in cfg.motions:
            body = motion.mask(state.capacity) & state.active
            step_d = motion.displacement(t1, prm) - motion.displacement(state.time, prm)
            x_star = jnp.where(body[:, None], x0 + step_d.astype(x0.dtype), x_star)
            u_star = jnp.where(body[:, None], motion.velocity(t1, prm).astype(u_star.dtype), u_star)
    return sc.replace(x=x_star, u=u_star, u_wall=u_star)


def neighbours_star(state: ParticleState, sc: Scratch, cfg: StaticConfig) -> Scratch:
    """Table at r*, and the near view (radius re_near) the short-range operators read."""
    with jax.named_scope("neighbours_star"):
        nbr, status = neighbors.update(sc.nbr, sc.x, state.active, cfg, sc.status, state.kind)
        near_nbr = neighbors.near_view(nbr, cfg)
        near = ops.make_pairs(sc.x, near_nbr, state.active, near_nbr.idx < state.capacity)
    return sc.replace(nbr=nbr, near_nbr=near_nbr, near=near, status=status)


def collide(pairs: ops.Pairs, velocity, position, fluid, is_fluid_j, r_c, restitution, dt):
    """Collision model: approaching pairs closer than ``r_c`` (m) exchange an impulse along the
    line of centres (Koshizuka et al. 1998). Jacobi style (old velocities of j), equal fluid
    masses, walls of infinite mass. Returns (u, x) of fluid particles after the correction."""
    close = pairs.valid & (pairs.r < r_c)
    # q = (u_i - u_j) . r_ij = v_n r, and the impulse share * v_n along e = r_ij / r is
    # (share q / r^2) r_ij: one division per pair instead of one per component
    u_i = ops.row_part(velocity, pairs.rows)
    q = sum((u_i[:, c:c + 1] - ops.gather(velocity[:, c], pairs.idx, masked=True)) * d
            for c, d in enumerate(pairs.rc))  # d = 0 in padding
    share = jnp.where(is_fluid_j, 0.5, 1.0) * (1.0 + restitution)  # reduced mass / m_i
    coef = jnp.where(close & (q > 0), share * q / (pairs.r * pairs.r), 0.0)
    du = -ops.pair_sum(coef, pairs)
    du = jnp.where(fluid[:, None], du, 0.0)
    return velocity + du, position + dt * du


def collisions(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Collisions on the near table (collision_ratio <= 1 <= re_near: it holds every colliding
    pair), then the full table's geometry at the corrected r*."""
    near, u_star, x_star = sc.near, sc.u, sc.x
    if cfg.collision:
        with jax.named_scope("collisions"):
            is_fluid_j = kind_mask(sc.near_nbr, near, state.kind == Kind.FLUID, (Kind.FLUID,))
            u_star, x_star = collide(near, u_star, x_star, sc.fluid, is_fluid_j,
                                     prm.collision_ratio * cfg.l0, prm.restitution, prm.dt)
            near = ops.make_pairs(x_star, sc.near_nbr, state.active, near.valid)  # same table
    with jax.named_scope("pairs_star"):
        pairs = ops.make_pairs(x_star, sc.nbr, state.active, sc.nbr.idx < state.capacity)
    return sc.replace(x=x_star, u=u_star, near=near, pairs=pairs)


def number_density(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """PND n* and the kernel weights at r* (and the Wendland density at r* under
    ``Density.WENDLAND``), gathered into the pressure model's StepContext."""
    with jax.named_scope("number_density"):
        w_pnd = ops.weight(sc.near, cfg.re_pnd * cfg.l0)
        n_star = ops.number_density(w_pnd, state.capacity)
        member_near = member_mask(sc, cfg, sc.near_nbr, sc.near)
        w_grad = ops.weight(sc.near, cfg.re_grad * cfg.l0, member_near)
        w_lap = ops.weight(sc.pairs, cfg.re_lap * cfg.l0, member_mask(sc, cfg, sc.nbr, sc.pairs))
        density = (ops.wendland_density(sc.near, cfg.re_pnd * cfg.l0)
                   if cfg.density == Density.WENDLAND else None)
    ctx = StepContext(cfg=cfg, prm=prm, pnd=state.pnd, pnd_prev=state.pnd_prev, pairs=sc.near,
                      w_pnd=w_pnd, w_grad=w_grad, w_lap=w_lap, n_star=n_star,
                      velocity_star=sc.u, member=sc.member, density=density)
    return sc.replace(ctx=ctx, member_near=member_near)


def surface(sc: Scratch, cfg: StaticConfig) -> Scratch:
    """The pressure model's free-surface rows (Dirichlet p = 0) and the unknowns."""
    with jax.named_scope("surface"):
        free = cfg.model.free_surface(sc.ctx)
    return sc.replace(free=free, inner=sc.member & ~free)


def pressure(sc: Scratch, cfg: StaticConfig, prm: Params, p0: jax.Array) -> Scratch:
    """Assemble and solve the PPE from the previous pressure ``p0`` (:func:`ppe.solve_step`)."""
    with jax.named_scope("solve"):
        model, ctx = cfg.model, sc.ctx
        a_lap = 2 * cfg.dim / (cfg.lam * cfg.n0_lap)
        system = ppe.assemble_system(sc.pairs.idx, ctx.w_lap, sc.inner, sc.member,
                                     model.source(ctx), prm.rho, prm.alpha, prm.dt, a_lap,
                                     model.diag_scale(ctx))
        p, iters, res, coarse, status = ppe.solve_step(system, p0, sc.x, sc.coarse, cfg, sc.status)
        p = jnp.where(sc.inner, ops.to_slots(p, p0.shape[0]), 0.0)
        if cfg.clamp_negative:
            p = jnp.maximum(p, 0.0)
    return sc.replace(p=p, iters=iters, res=res, coarse=coarse, status=status)


def correct(sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Corrector: u^{k+1} = u* - dt grad p / rho, r^{k+1} = r* - dt^2 grad p / rho (fluid)."""
    with jax.named_scope("correct"):
        grad_p = cfg.model.pressure_gradient(sc.ctx, sc.p)
        acc_p = jnp.where(sc.fluid[:, None], -grad_p / prm.rho, 0.0)
        u_new = sc.u + prm.dt * acc_p
        x_new = sc.x + prm.dt**2 * acc_p
    return sc.replace(x=x_new, u=u_new, grad_p=grad_p)


def advance_solid(sd, prm: Params, cfg: StaticConfig, force, status):
    """The elastic body's sub-steps for one step under the slot forces ``force`` (N, 2) N/m,
    with the sub-step stability check (E and rho_s are traced, the sub-step count is static).
    Returns (SolidState, structure-particle positions, velocities, status)."""
    sd, xa, va = elastic.advance(sd, cfg.solid, prm, force)
    status = set_status(status, Status.SOLID_TIMESTEP,
                        elastic.substep_courant(cfg.solid, prm) > cfg.solid.cfl_max)
    return sd, xa, va, status


def structure(sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Staggered coupling: the fluid step saw the structure at t^k; its load now drives the
    elastic sub-steps, and the structure particles follow the solid to t^{k+1}."""
    if cfg.solid is None:
        return sc
    with jax.named_scope("structure"):
        force, fw = elastic.fluid_load(sc.ctx, cfg.model, sc.p, sc.grad_p, sc.fluid, sc.structure,
                                       cfg.solid.coupling)
        solid, xa, va, status = advance_solid(sc.solid, prm, cfg, force, sc.status)
        solid = solid.replace(fw=fw)
        x_new = sc.x.at[cfg.solid.start:cfg.solid.stop].set(xa)
    return sc.replace(x=x_new, solid=solid, solid_velocity=va, status=status)


def filter_velocity(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """The consistent velocity filter (:mod:`jaxmps.numerics.filtering`) on the corrected
    velocities at r^{k+1}, over fluid neighbours within the gradient radius."""
    if not cfg.velocity_filter:
        return sc
    with jax.named_scope("velocity_filter"):
        pairs_new = ops.make_pairs(sc.x, sc.near_nbr, state.active, sc.near.valid)  # same table
        fluid_j = kind_mask(sc.near_nbr, pairs_new, sc.fluid, (Kind.FLUID,))
        w = ops.weight(pairs_new, cfg.re_grad * cfg.l0, fluid_j)
        du = filtering.filter_velocity(pairs_new, w, sc.u, sc.fluid, prm.velocity_filter,
                                       cfg.n0_grad, cfg.dim)
    return sc.replace(u=sc.u + du)


def shift(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """Particle shifting after the structure moved (the fluid is shifted against the walls where
    they now are). Neither the free surface nor its neighbours move: a shifted second row would
    push into the surface row and throw it up."""
    if not cfg.shifting:
        return sc
    with jax.named_scope("shifting"):
        n = state.capacity
        pairs_new = ops.make_pairs(sc.x, sc.near_nbr, state.active, sc.near.valid)  # same table
        w_sh = ops.weight(pairs_new, cfg.re_pnd * cfg.l0)
        near_free = ops.to_slots(
            jnp.any((w_sh > 0) & ops.neighbour_mask(sc.free, pairs_new), axis=1), n, False)
        dr, du = shifting.shift(
            pairs_new, w_sh, sc.u, sc.fluid & ~sc.free & ~near_free,
            sc.member_near, prm.shift, cfg.l0, cfg.n0_pnd,  # same table: the mask of r* holds
            cfg.n0_grad, cfg.re_grad, cfg.dim)
    return sc.replace(x=sc.x + dr, u=sc.u + du)


def diagnostics(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> Scratch:
    """PND at r^{k+1}, Courant number, finiteness and the domain check (a particle leaving the
    domain stops the run, or becomes a ghost under ``OutOfDomain.REMOVE``)."""
    with jax.named_scope("diagnostics"):
        x_new, u_new, status, nbr = sc.x, sc.u, sc.status, sc.nbr
        pairs_new = ops.make_pairs(x_new, sc.near_nbr, state.active, sc.near.valid)  # same table
        pnd_new = ops.number_density(ops.weight(pairs_new, cfg.re_pnd * cfg.l0), state.capacity)
        # a diagnostic, cut from differentiation: sqrt's derivative at a speed of exactly 0
        # (a wall row, a particle at rest) is infinite, and 0 * inf would poison the gradient
        u_diag = jax.lax.stop_gradient(u_new)
        speed = jnp.sqrt(jnp.sum(jnp.where(sc.fluid[:, None], u_diag, 0.0) ** 2, axis=1))
        courant = jnp.max(speed) * prm.dt / cfg.l0
        status = set_status(status, Status.COURANT, courant > cfg.courant_max)
        finite = (jnp.all(jnp.isfinite(x_new)) & jnp.all(jnp.isfinite(u_new))
                  & jnp.all(jnp.isfinite(sc.p)))
        status = set_status(status, Status.NONFINITE, ~finite)
        lo = jnp.asarray(cfg.domain_lo, x_new.dtype)
        hi = jnp.asarray(cfg.domain_hi, x_new.dtype)
        outside = state.active & ~jnp.all((x_new >= lo) & (x_new <= hi), axis=1)
        if cfg.out_of_domain == OutOfDomain.REMOVE:
            active = state.active & ~outside  # splash thrown out becomes a ghost
            nbr = jax.lax.cond(neighbors.batch_any(jnp.any(outside), cfg),
                               lambda: neighbors.drop_inactive(nbr, active), lambda: nbr)
        else:
            active = state.active
            status = set_status(status, Status.OUT_OF_DOMAIN, jnp.any(outside))
    return sc.replace(pnd=pnd_new, courant=courant, status=status, active=active, nbr=nbr)


def finish(state: ParticleState, sc: Scratch, cfg: StaticConfig, prm: Params) -> ParticleState:
    """The state at t^{k+1}: fluid velocities from the step, walls keep theirs (moving walls
    their law's at t^{k+1}), structure particles the solid's."""
    u_keep = state.velocity if sc.moving is None else jnp.where(sc.moving[:, None], sc.u_wall,
                                                                sc.u_start)
    u_out = jnp.where(sc.fluid[:, None], sc.u, u_keep)
    if cfg.solid is not None:
        u_out = u_out.at[cfg.solid.start:cfg.solid.stop].set(sc.solid_velocity)
    flag = jnp.where(sc.inner, Surface.INNER, jnp.where(sc.free, Surface.SURFACE, Surface.IGNORED))
    return state.replace(
        position=sc.x, velocity=u_out, pressure=sc.p, active=sc.active, solid=sc.solid,
        pnd=sc.pnd, pnd_prev=state.pnd, surface=flag.astype(jnp.int8), time=state.time + prm.dt,
        step=state.step + 1, status=sc.status, nbr=sc.nbr, coarse=sc.coarse,
        cg_iterations=sc.iters.astype(jnp.int32),
        cg_residual=sc.res.astype(state.cg_residual.dtype),
        courant=sc.courant.astype(state.courant.dtype))
