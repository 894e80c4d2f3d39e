"""The semi-implicit MPS step as a flat sequence of named phases, and chunked scans of it.

Order as in the Koshizuka-lab sample code and MPS-Basic ``MPS::stepForward`` (``method.md`` §2.1):

    neighbours -> walls (velocity at t^k) -> explicit forces -> predict -> walls move ->
    collisions -> number density -> surface -> source -> solve -> clamp -> pressure gradient ->
    correct -> [structure] -> [shifting] -> diagnostics

Prescribed wall motions (``cfg.motions``, :mod:`jaxmps.wavemaker`): before the explicit forces
the moving particles carry the law's velocity U(t^k), so the viscous term sees the moving wall;
after the prediction they are placed at X(t^{k+1}) with velocity U(t^{k+1}), so the PND at r*
(BP, IP1), the divergence of u* (IP2) and the collisions see the wall where it will be when the
pressure acts. With no motion these phases are absent and the step is unchanged.

Elastic structure (``cfg.solid``, :mod:`jaxmps.elastic`): wet structure particles are PPE members
(moving walls at t^k); after the corrector the fluid load drives the solid's sub-steps and the
structure particles move with it (the ``structure`` phase). A case without fluid runs
:func:`solid_step` alone.

Each phase runs under ``jax.named_scope`` so that a profile reads like the algorithm. The step is a
pure function ``(state, params) -> state`` of fixed shapes; :func:`make_chunk` scans it
``length`` times with no host round-trip, and skips every step after an error bit is set so that
the host sees the state at the failing step.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from . import elastic, neighbors, shifting
from . import operators as ops
from . import ppe
from .config import StaticConfig
from .params import Params
from .pressure_models import PressureModel, StepContext
from .state import Kind, ParticleState, Status, Surface, set_status
from .validation import ConfigError


def _masks(state: ParticleState):
    """(fluid, member) masks; structure particles join the PPE members only when wet (below)."""
    fluid = state.active & (state.kind == Kind.FLUID)
    member = state.active & ((state.kind == Kind.FLUID) | (state.kind == Kind.WALL))
    return fluid, member


def _advance_solid(sd, prm: Params, cfg: StaticConfig, force, status):
    """The elastic body's sub-steps for one step under the slot forces ``force`` (N, 2) N/m,
    with the sub-step stability check (E and rho_s are traced, the sub-step count is static).
    Returns (SolidState, structure-particle positions, velocities, status)."""
    sd, xa, va = elastic.advance(sd, cfg.solid, prm, force)
    status = set_status(status, Status.SOLID_TIMESTEP,
                        elastic.substep_courant(cfg.solid, prm) > cfg.solid.cfl_max)
    return sd, xa, va, status


def solid_step(state: ParticleState, prm: Params, cfg: StaticConfig) -> ParticleState:
    """A step of a case with no fluid: the elastic body alone (its particles are the slots)."""
    sm = cfg.solid
    with jax.named_scope("structure"):
        sd, xa, va, status = _advance_solid(state.solid, prm, cfg,
                                            jnp.zeros_like(state.position), state.status)
    sl = slice(sm.start, sm.stop)
    x, u = state.position.at[sl].set(xa), state.velocity.at[sl].set(va)
    status = set_status(status, Status.NONFINITE,
                        ~(jnp.all(jnp.isfinite(sd.position)) & jnp.all(jnp.isfinite(sd.velocity))))
    return state.replace(position=x, velocity=u, solid=sd, time=state.time + prm.dt,
                         step=state.step + 1, status=status)


def collide(pairs: ops.Pairs, velocity, position, fluid, is_fluid_j, r_c, restitution, dt):
    """Collision model (``method.md`` §2.7): approaching pairs closer than ``r_c`` (m) exchange
    an impulse along the line of centres. Jacobi style (old velocities of j), equal fluid masses,
    walls of infinite mass. Returns (u, x) of fluid particles after the correction."""
    close = pairs.valid & (pairs.r < r_c)
    # q = (u_i - u_j) . r_ij = v_n r, and the impulse share * v_n along e = r_ij / r is
    # (share q / r^2) r_ij: one division per pair instead of one per component (~1 ms at dx 0.01)
    u_i = ops.row_part(velocity, pairs.rows)
    q = sum((u_i[:, c:c + 1] - ops.gather(velocity[:, c], pairs.idx, masked=True)) * d  # d = 0 in padding
            for c, d in enumerate(pairs.rc))
    share = jnp.where(is_fluid_j, 0.5, 1.0) * (1.0 + restitution)  # reduced mass / m_i
    coef = jnp.where(close & (q > 0), share * q / (pairs.r * pairs.r), 0.0)
    du = -ops.pair_sum(coef, pairs)
    du = jnp.where(fluid[:, None], du, 0.0)
    return velocity + du, position + dt * du


def step(state: ParticleState, prm: Params, cfg: StaticConfig,
         model: PressureModel) -> ParticleState:
    """Advance every particle by one time step ``prm.dt``."""
    if cfg.solid is not None and cfg.solid.solid_only:
        return solid_step(state, prm, cfg)
    dt, rho = prm.dt, prm.rho
    fluid, member = _masks(state)
    status = state.status
    x, u = state.position, state.velocity
    gravity = jnp.stack([prm.gx, prm.gz])

    with jax.named_scope("neighbours_k"):
        nbr, status = neighbors.update(state.nbr, x, state.active, cfg, status, state.kind)
        # the table lists active particles only (built so, and drop_inactive below): a slot is
        # a real neighbour iff its index is below N, with no gather of the active mask
        n = state.capacity
        pairs = ops.make_pairs(x, nbr, state.active, nbr.idx < n)

    structure = jnp.zeros_like(fluid)
    if cfg.solid is not None:
        # method.md 6.2: structure particles within the Laplacian radius of fluid are PPE
        # members (moving walls); deeper or dry ones only complete the PND, like dummies
        with jax.named_scope("structure_wet"):
            w_f = ops.weight(pairs, cfg.re_lap * cfg.l0, fluid)
            structure = (state.active & (state.kind == Kind.STRUCTURE)
                         & (ops.neighbour_count(w_f, n) > 0))
            member = member | structure

    moving, u_wall_new = None, None
    if cfg.motions:
        with jax.named_scope("walls_velocity"):
            moving = jnp.zeros(state.capacity, bool)
            for motion in cfg.motions:  # static tuple of bodies, not particles
                body = motion.mask(state.capacity) & state.active
                moving = moving | body
                u = jnp.where(body[:, None], motion.velocity(state.time, prm).astype(u.dtype), u)

    def kind_mask(table, on, mask, kinds):
        """(N, K) bool mask_j of ``on``'s pairs: read from the table's stored kinds (``mask`` is
        the slots of ``kinds``) or, for a table without them, gathered."""
        if table.kind is None:
            return ops.neighbour_mask(mask, on)
        return functools.reduce(jnp.logical_or, [table.kind == k for k in kinds])

    def member_j(table, on):  # neighbour j is a PPE member
        if cfg.solid is not None:  # wet structure joins the members: a per-step mask
            return ops.neighbour_mask(member, on)
        return kind_mask(table, on, member, (Kind.FLUID, Kind.WALL))

    with jax.named_scope("explicit_forces"):
        w_lap = ops.weight(pairs, cfg.re_lap * cfg.l0, member_j(nbr, pairs))
        visc = ops.laplacian(pairs, w_lap, u, cfg.n0_lap, cfg.lam, cfg.dim)
        acc = jnp.where(fluid[:, None], gravity + prm.nu * visc, 0.0)

    with jax.named_scope("predict"):
        u_star = u + dt * acc
        x_star = x + dt * jnp.where(fluid[:, None], u_star, 0.0)

    if cfg.motions:
        with jax.named_scope("walls_move"):
            t1 = state.time + dt
            for motion in cfg.motions:
                body = motion.mask(state.capacity) & state.active
                step_d = motion.displacement(t1, prm) - motion.displacement(state.time, prm)
                x_star = jnp.where(body[:, None], x + step_d.astype(x.dtype), x_star)
                u_star = jnp.where(body[:, None], motion.velocity(t1, prm).astype(u.dtype), u_star)
            u_wall_new = u_star

    with jax.named_scope("neighbours_star"):
        nbr, status = neighbors.update(nbr, x_star, state.active, cfg, status, state.kind)
        # the short-range operators (PND, gradient, collisions, ...) read the narrower near
        # table; the full table's geometry is needed only after the collisions (Laplacian)
        near_nbr = neighbors.near_view(nbr, cfg)
        near = ops.make_pairs(x_star, near_nbr, state.active, near_nbr.idx < n)

    if cfg.collision:
        with jax.named_scope("collisions"):
            # collision_ratio <= 1 <= re_near (Params bounds, StaticConfig.re_near): the near
            # table holds every colliding pair
            is_fluid_j = kind_mask(near_nbr, near, state.kind == Kind.FLUID, (Kind.FLUID,))
            u_star, x_star = collide(near, u_star, x_star, fluid, is_fluid_j,
                                     prm.collision_ratio * cfg.l0, prm.restitution, dt)
            near = ops.make_pairs(x_star, near_nbr, state.active, near.valid)  # same table
    with jax.named_scope("pairs_star"):
        pairs = ops.make_pairs(x_star, nbr, state.active, nbr.idx < n)

    with jax.named_scope("number_density"):
        # pairs.valid already holds "j active"; the member masks come from the stored kinds
        w_pnd = ops.weight(near, cfg.re_pnd * cfg.l0)
        n_star = ops.number_density(w_pnd, n)
        member_near = member_j(near_nbr, near)  # on the near table, like every ctx field
        w_grad = ops.weight(near, cfg.re_grad * cfg.l0, member_near)
        w_lap = ops.weight(pairs, cfg.re_lap * cfg.l0, member_j(nbr, pairs))

    ctx = StepContext(cfg=cfg, prm=prm, pnd=state.pnd, pnd_prev=state.pnd_prev, pairs=near,
                      w_pnd=w_pnd, w_grad=w_grad, w_lap=w_lap, n_star=n_star,
                      velocity_star=u_star, member=member)

    with jax.named_scope("surface"):
        free = model.free_surface(ctx)
        inner = member & ~free
        flag = jnp.where(inner, Surface.INNER, jnp.where(free, Surface.SURFACE, Surface.IGNORED))

    with jax.named_scope("solve"):
        a_lap = 2 * cfg.dim / (cfg.lam * cfg.n0_lap)
        # the system's rows are the table's (R of the N slots: the dummies without a row are
        # never unknowns), and so are the CG vectors
        rows = pairs.rows
        system = ppe.assemble_system(pairs.idx, w_lap, inner, member, model.source(ctx), rho,
                                     prm.alpha, dt, a_lap, model.diag_scale(ctx))
        if cfg.ppe_pack:
            system, packed_over = ppe.compact(system, cfg.ppe_width)
            status = set_status(status, Status.NEIGHBOR_OVERFLOW, packed_over)
        precond, coarse = None, state.coarse
        if cfg.preconditioner in ("two_level", "additive"):
            frozen = jax.lax.stop_gradient(system)
            xs = jax.lax.stop_gradient(x_star[:rows])
            blank = ppe.stale_coarse_level(rows, cfg.coarse_capacity, cfg.coarse_levels)
            if coarse is None:  # a state made without a kept level: a fresh one every step
                level, agg = ppe.refresh(blank, frozen, xs, cfg)
            elif not ppe.same_layout(coarse, blank):
                raise ConfigError(
                    f"the state's coarse level has {coarse.inverse.shape[0]} unknowns over "
                    f"{coarse.agg.shape[0]} rows and {len(coarse.levels)} grids, but the "
                    f"configuration has {cfg.coarse_capacities[-1]} over the table's {rows} rows "
                    f"and {len(cfg.coarse_levels)} grids: build the state with this "
                    "configuration (jaxmps.make_case), or pass state.replace(coarse=None)")
            else:
                level, agg = ppe.refresh(coarse, frozen, xs, cfg,
                                         lambda flag: neighbors.batch_any(flag, cfg))
                coarse = level
            # no grids: the dense coarse solve (ppe.two_level)
            precond = ppe.multilevel(frozen, agg, level.levels, level.inverse,
                                     additive=cfg.preconditioner == "additive")
        p, iters, res = ppe.solve(system, state.pressure[:rows], cfg.cg_tol, cfg.cg_maxiter,
                                  precond)
        p = ops.to_slots(p, n)
        not_conv = ((res > cfg.cg_tol) & (iters >= cfg.cg_maxiter)) | ~jnp.isfinite(res)
        status = set_status(status, Status.CG_NOT_CONVERGED, not_conv)
        p = jnp.where(inner, p, 0.0)
        if cfg.clamp_negative:
            p = jnp.maximum(p, 0.0)

    with jax.named_scope("correct"):
        grad_p = model.pressure_gradient(ctx, p)
        acc_p = jnp.where(fluid[:, None], -grad_p / rho, 0.0)
        u_new = u_star + dt * acc_p
        x_new = x_star + dt**2 * acc_p

    solid = state.solid
    if cfg.solid is not None:
        # staggered coupling: the fluid step saw the structure at t^k; its load now drives
        # n_sub elastic sub-steps, and the structure particles follow the solid to t^{k+1}
        with jax.named_scope("structure"):
            force, fw = elastic.fluid_load(ctx, model, p, grad_p, fluid, structure,
                                           cfg.solid.coupling)
            solid, xa, va, status = _advance_solid(state.solid, prm, cfg, force, status)
            solid = solid.replace(fw=fw)
            x_new = x_new.at[cfg.solid.start:cfg.solid.stop].set(xa)

    if cfg.shifting:
        # after the structure moved: the fluid is shifted against the walls where they now are
        with jax.named_scope("shifting"):
            pairs_new = ops.make_pairs(x_new, near_nbr, state.active, near.valid)  # same table
            w_sh = ops.weight(pairs_new, cfg.re_pnd * cfg.l0)
            # neither the free surface nor its neighbours move: a shifted second row would
            # push into the surface row and throw it up
            near_free = ops.to_slots(
                jnp.any((w_sh > 0) & ops.neighbour_mask(free, pairs_new), axis=1), n, False)
            dr, du = shifting.shift(
                pairs_new, w_sh, u_new, fluid & ~free & ~near_free,
                member_near, prm.shift, cfg.l0, cfg.n0_pnd,  # same table: the mask of r* holds
                cfg.n0_grad, cfg.re_grad, cfg.dim)
            x_new, u_new = x_new + dr, u_new + du

    with jax.named_scope("diagnostics"):
        pairs_new = ops.make_pairs(x_new, near_nbr, state.active, near.valid)  # same table
        pnd_new = ops.number_density(ops.weight(pairs_new, cfg.re_pnd * cfg.l0), n)
        speed = jnp.sqrt(jnp.sum(jnp.where(fluid[:, None], u_new, 0.0) ** 2, axis=1))
        courant = jnp.max(speed) * dt / cfg.l0
        status = set_status(status, Status.COURANT, courant > cfg.courant_max)
        finite = (jnp.all(jnp.isfinite(x_new)) & jnp.all(jnp.isfinite(u_new))
                  & jnp.all(jnp.isfinite(p)))
        status = set_status(status, Status.NONFINITE, ~finite)
        lo = jnp.asarray(cfg.domain_lo, x_new.dtype)
        hi = jnp.asarray(cfg.domain_hi, x_new.dtype)
        outside = state.active & ~jnp.all((x_new >= lo) & (x_new <= hi), axis=1)
        if cfg.out_of_domain == "remove":
            active = state.active & ~outside  # splash thrown out becomes a ghost
            nbr = jax.lax.cond(neighbors.batch_any(jnp.any(outside), cfg),
                               lambda: neighbors.drop_inactive(nbr, active), lambda: nbr)
        else:
            active = state.active
            status = set_status(status, Status.OUT_OF_DOMAIN, jnp.any(outside))

    u_keep = u if moving is None else jnp.where(moving[:, None], u_wall_new, u)
    u_out = jnp.where(fluid[:, None], u_new, u_keep)
    if cfg.solid is not None:
        u_out = u_out.at[cfg.solid.start:cfg.solid.stop].set(va)
    return state.replace(
        position=x_new, velocity=u_out, pressure=p, active=active, solid=solid,
        pnd=pnd_new, pnd_prev=state.pnd, surface=flag.astype(jnp.int8), time=state.time + dt,
        step=state.step + 1, status=status, nbr=nbr, coarse=coarse,
        cg_iterations=iters.astype(jnp.int32),
        cg_residual=res.astype(state.cg_residual.dtype), courant=courant.astype(state.courant.dtype))


def diagnostics(state: ParticleState) -> dict[str, jax.Array]:
    """Per-step solver diagnostics recorded beside the probes."""
    return {
        "cg_iterations": state.cg_iterations,
        "cg_residual": state.cg_residual,
        "courant": state.courant,
        "max_neighbors": jnp.max(state.nbr.count),
        "n_active": jnp.sum(state.active).astype(jnp.int32),
        "status": state.status,
    }


def scan_steps(state, prm, cfg, model, probes, length, n_valid=None):
    """Scan ``length`` steps; returns (final state, per-step outputs).

    Steps with index >= ``n_valid`` (a traced int) or after an error bit is set are skipped, so a
    single compiled chunk length serves every chunk of a run, the last one included.
    Outputs: dict with one entry per probe name and per :func:`diagnostics` key, leading axis
    ``length``, plus ``time``.
    """
    n_valid = length if n_valid is None else n_valid

    def body(s, i):
        go = (i < n_valid) & (s.status == 0)
        s = jax.lax.cond(go, lambda t: step(t, prm, cfg, model), lambda t: t, s)
        out = {p.name: p(s, cfg) for p in probes}
        out.update(diagnostics(s))
        out["time"] = s.time
        return s, out

    return jax.lax.scan(body, state, jnp.arange(length))


@functools.lru_cache(maxsize=64)
def make_chunk(cfg: StaticConfig, model: PressureModel, probes: tuple, length: int):
    """Jitted ``chunk(state, params, n_valid) -> (state, outputs)``, cached per configuration
    so that every run, test and notebook cell with the same shapes reuses one compilation."""

    @jax.jit
    def chunk(state, prm, n_valid):
        return scan_steps(state, prm, cfg, model, probes, length, n_valid)

    return chunk
