"""Elastic structures: total-Lagrangian corrected particles (Kondo's formulation, docs/method.md).

The solid is a set of particles of its own spacing ``ds`` (it may differ from the fluid's l0). At
t = 0 every particle i records its reference position X_i, a fixed neighbour list N_i (|X_j - X_i|
< r_e, r_e = 2.3 ds), the weights w0_ij = (r_e / |r0_ij|)^2 - 1 and the correction matrix
L_i = (sum_j w0_ij r0_ij (x) r0_ij)^-1. Each sub-step:

    F_i = (sum_j w0_ij r_ij (x) r0_ij) L_i                       deformation gradient
    E_i = (F_i^T F_i - I) / 2                                    Green-Lagrange strain
    S_i = lambda tr(E_i) I + 2 mu E_i                            St Venant-Kirchhoff
    t_ij = w0_ij (F_i S_i L_i) r0_ij + c_a w0_ij (r_ij - F_i r0_ij)
    a_i = (sum_j t_ij - sum_{k: i in N_k} t_ki) / rho_s + g + f_i / (rho_s V)

The second part of t_ij is the zero-energy-mode force (c_a = d E_a / sum_j w0 r0^2 of the bulk
lattice, E_a = ``solid_art`` E). Both parts are the exact negative gradient of the energy
U = sum_i V (S_i : E_i / 2 + c_a / 2 sum_j w0_ij |r_ij - F_i r0_ij|^2) (F_i is the weighted
least-squares fit of the r_ij, so its own variation drops out), so forces are pairwise equal and
opposite and the symplectic-Euler update conserves energy; :func:`energy` is that U.
Plane strain by default (the Lame constants of E, nu); plane stress uses lambda* = 2 lambda mu /
(lambda + 2 mu). Clamped particles keep x = X, v = 0 and act as neighbours, so the root sees a
proper boundary.

Static structure (which slots, how many sub-steps, the coupling) is a :class:`SolidModel`, part
of :class:`~jaxmps.config.StaticConfig`; reference data and the solid's own positions and
velocities are a :class:`SolidState` in ``ParticleState.solid``; E, nu, rho_s and E_a / E are
traced :class:`~jaxmps.params.Params` leaves (``E``, ``poisson``, ``rho_s``, ``solid_art``).

Fluid coupling (:func:`fluid_load`, docs/method.md): the fluid sees the structure through
*structure* particles on its own lattice (kind ``STRUCTURE``, slots ``[start, stop)``), each
attached to the solid by bilinear interpolation in the reference configuration (the identity
when the spacings and lattices coincide). They are moving walls for the fluid; the fluid load on
them goes back to the solid particles through the transpose of the same interpolation, which
keeps the total force exactly.
"""
from __future__ import annotations

import dataclasses
import enum
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.models.pressure import correction_map
from jaxmps.numerics import operators as ops
from jaxmps.solid.coupling import COUPLINGS, Coupling

#: solid neighbour radius in units of ds (Kondo's MphElastic sample)
RE_SOLID = 2.3


class Plane(enum.StrEnum):
    """2-D reduction of the elastic body: plane strain (thick body) or plane stress (thin plate)."""

    STRAIN = "strain"
    STRESS = "stress"


CONSERVATIVE = COUPLINGS["conservative"]


@dataclasses.dataclass(frozen=True)
class SolidModel:
    """Static description of one elastic body (hashable; part of the compiled program).

    Attributes:
      ds: solid particle spacing, m.
      start, stop: slots ``[start, stop)`` of the fluid-lattice structure particles in
        ``ParticleState`` (empty range for a solid-only case that steps the solid particles
        themselves: then the slots are the solid particles, see ``solid_only``).
      n_sub: solid sub-steps per fluid step (static so that the step stays reverse-differentiable).
      plane: :class:`Plane` (strain or stress).
      coupling: a :class:`~jaxmps.solid.coupling.Coupling` strategy: ``Conservative`` (pairwise
        forces: the fluid receives exactly minus what the
        structure receives) or ``Study`` (the structure takes -V grad p at its own particles,
        as the 2009 study's MPS did; the Fw != Fs imbalance it reports follows).
      solid_only: no fluid; the ``ParticleState`` slots [start, stop) *are* the solid particles.
      cfl_max: largest sub-step Courant number dt_s c_p / ds accepted inside the step (measured:
        stable at 1.0, unstable at 1.3; a larger one, e.g. after E was raised by a calibration,
        sets ``Status.SOLID_TIMESTEP``).
    """

    ds: float
    start: int
    stop: int
    n_sub: int
    plane: Plane = Plane.STRAIN
    coupling: Coupling = CONSERVATIVE
    solid_only: bool = False
    cfl_max: float = 1.0

    @property
    def re(self) -> float:
        return RE_SOLID * self.ds

    @property
    def art_lattice_sum(self) -> float:
        """sum_j w0 r0^2 over a full square lattice of spacing ds, m^2 (the bulk value)."""
        m = int(math.ceil(RE_SOLID)) + 1
        ax = np.arange(-m, m + 1, dtype=np.float64)
        gx, gz = np.meshgrid(ax, ax, indexing="ij")
        r = np.sqrt(gx**2 + gz**2).ravel()
        r = r[(r > 0) & (r < RE_SOLID)]
        return float(np.sum(((RE_SOLID / r) ** 2 - 1.0) * r**2)) * self.ds**2


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SolidState:
    """Reference data and dynamic state of the elastic body (Ns solid particles).

    Attributes:
      position: (Ns, 2) m; velocity: (Ns, 2) m/s.
      load: (Ns, 2) N/m, fluid force received by each solid particle in the last step.
      fw: (2,) N/m, force the fluid exerted on the structure in the last step, summed on the
        fluid side (conservative coupling: pair by pair; equals ``load.sum(0)`` to round-off).
      ref: (Ns, 2) m, reference positions X.
      nbr: (Ns, Ks) int32 reference neighbours (padding = Ns).
      rev: (Ns, Ks) int32, flat index j * Ks + m of the slot m where i appears in j's list
        (padding = Ns * Ks).
      r0: (Ns, Ks, 2) m, X_j - X_i; w0: (Ns, Ks) weights (0 in padding).
      L: (Ns, 2, 2) 1/m^2, correction matrices.
      fixed: (Ns,) bool, clamped particles.
      attach_idx: (Na, 4) int32 solid particles each structure particle interpolates from.
      attach_w: (Na, 4) bilinear weights (rows sum to 1).
      attach_ref: (Na, 2) m, reference positions of the structure particles.
    """

    position: jax.Array
    velocity: jax.Array
    load: jax.Array
    fw: jax.Array
    ref: jax.Array
    nbr: jax.Array
    rev: jax.Array
    r0: jax.Array
    w0: jax.Array
    L: jax.Array
    fixed: jax.Array
    attach_idx: jax.Array
    attach_w: jax.Array
    attach_ref: jax.Array

    def replace(self, **changes) -> SolidState:
        return dataclasses.replace(self, **changes)


# ------------------------------------------------------------------------------------------------
# host-side construction

def rectangle(x0: float, z0: float, width: float, height: float, ds: float) -> np.ndarray:
    """(n, 2) solid particles filling [x0, x0 + width] x [z0, z0 + height] (m) on a lattice of
    spacing ds, each at the centre of its ds x ds cell (so the body's faces are the rectangle's)."""
    nx, nz = int(round(width / ds)), int(round(height / ds))
    if nx < 1 or nz < 1:
        raise ValueError(f"solid_dx={ds:g} m is too coarse for a {width:g} x {height:g} m body")
    i, j = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
    return np.stack([x0 + (i.ravel() + 0.5) * ds, z0 + (j.ravel() + 0.5) * ds], axis=1)


def attach_weights(ref: np.ndarray, points: np.ndarray, ds: float):
    """Bilinear interpolation of points (Na, 2) from a lattice of solid particles ``ref`` (Ns, 2).

    Each point takes the four lattice nodes of the cell it lies in (indices of the lower-left
    node by floor in lattice units, clipped to the body); a missing node falls back to the
    nearest present one. A point on a node gets that node with weight 1.

    Returns:
      (idx (Na, 4) int32, w (Na, 4)): rows of w sum to 1.
    """
    origin = ref.min(axis=0)
    key = np.rint((ref - origin) / ds).astype(np.int64)
    lookup = {(int(a), int(b)): n for n, (a, b) in enumerate(key)}
    hi = key.max(axis=0)
    u = (points - origin) / ds
    base = np.clip(np.floor(u + 1e-9).astype(np.int64), 0, np.maximum(hi - 1, 0))
    f = np.clip(u - base, 0.0, 1.0)
    idx = np.zeros((len(points), 4), np.int32)
    w = np.zeros((len(points), 4))
    for p in range(len(points)):
        corners = [(0, 0), (1, 0), (0, 1), (1, 1)]
        for c, (di, dj) in enumerate(corners):
            k = (int(base[p, 0] + di), int(base[p, 1] + dj))
            n = lookup.get(k)
            if n is None:
                n = int(np.argmin(np.sum((ref - points[p]) ** 2, axis=1)))
            idx[p, c] = n
            w[p, c] = (f[p, 0] if di else 1 - f[p, 0]) * (f[p, 1] if dj else 1 - f[p, 1])
    w /= w.sum(axis=1, keepdims=True)
    return idx, w


def make_solid_state(ref: np.ndarray, fixed: np.ndarray, ds: float, attach_points: np.ndarray,
                     dtype, velocity: np.ndarray | None = None) -> SolidState:
    """Reference neighbour lists, weights and correction matrices of a solid at rest (or with an
    initial ``velocity``, (Ns, 2) m/s).

    Raises:
      ValueError: a particle with fewer than two non-collinear neighbours (L singular).
    """
    from scipy.spatial import cKDTree

    ref = np.asarray(ref, np.float64)
    re = RE_SOLID * ds
    tree = cKDTree(ref)
    lists = tree.query_ball_point(ref, r=re * (1 - 1e-12))
    lists = [[j for j in sorted(l) if j != i] for i, l in enumerate(lists)]
    k = max(1, max(len(l) for l in lists))
    ns = len(ref)
    nbr = np.full((ns, k), ns, np.int32)
    for i, l in enumerate(lists):
        nbr[i, :len(l)] = l
    valid = nbr < ns
    rev = np.full((ns, k), ns * k, np.int32)
    slot = {(i, j): m for i, l in enumerate(lists) for m, j in enumerate(l)}
    for i, l in enumerate(lists):
        for m, j in enumerate(l):
            rev[i, m] = j * k + slot[(j, i)]
    r0 = np.where(valid[..., None], ref[np.minimum(nbr, ns - 1)] - ref[:, None, :], 0.0)
    dist = np.sqrt(np.sum(r0**2, axis=-1))
    w0 = np.where(valid, (re / np.where(valid, dist, 1.0)) ** 2 - 1.0, 0.0)
    A = np.einsum("ik,ika,ikb->iab", w0, r0, r0)
    det = np.linalg.det(A)
    if np.any(np.abs(det) < 1e-12 * (ds**2 * 10) ** 2):
        raise ValueError("a solid particle has too few neighbours for the correction matrix "
                         "(the body is thinner than two particles): use a smaller solid_dx")
    L = np.linalg.inv(A)
    idx, w = attach_weights(ref, np.asarray(attach_points, np.float64), ds)
    v = np.zeros_like(ref) if velocity is None else np.asarray(velocity, np.float64)
    v = np.where(np.asarray(fixed)[:, None], 0.0, v)
    as_ = lambda a: jnp.asarray(a, dtype)  # noqa: E731
    return SolidState(
        position=as_(ref), velocity=as_(v), load=jnp.zeros((ns, 2), dtype),
        fw=jnp.zeros((2,), dtype), ref=as_(ref), nbr=jnp.asarray(nbr), rev=jnp.asarray(rev),
        r0=as_(r0), w0=as_(w0), L=as_(L), fixed=jnp.asarray(fixed, bool), attach_idx=jnp.asarray(idx),
        attach_w=as_(w), attach_ref=as_(attach_points))


# ------------------------------------------------------------------------------------------------
# mechanics (traced)

def lame_constants(E, nu, plane: str = "strain"):
    """(lambda, mu) in Pa from E (Pa) and nu: plane strain, or plane stress (lambda* = 2 lambda mu
    / (lambda + 2 mu)). Plain arithmetic: works on floats (host) and traced arrays alike."""
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    if plane == "stress":
        lam = 2 * lam * mu / (lam + 2 * mu)
    return lam, mu


def lame(prm, plane: str):
    """(lambda, mu) in Pa of the traced ``Params`` (see :func:`lame_constants`)."""
    return lame_constants(prm.E, prm.poisson, plane)


def p_wave_speed(prm, plane: str):
    """c_p = sqrt((lambda + 2 mu) / rho_s), m/s."""
    lam, mu = lame(prm, plane)
    return jnp.sqrt((lam + 2 * mu) / prm.rho_s)


def _mat(a00, a01, a10, a11):
    return jnp.stack([jnp.stack([a00, a01], -1), jnp.stack([a10, a11], -1)], -2)


def _kinematics(x, sd: SolidState):
    """(r_ij components (rx, rz) each (Ns, Ks), F as four (Ns,) components) at positions x.

    Written component by component: XLA's CPU code for batches of 2 x 2 products is several
    times slower than the plain element-wise form (measured 0.8 ms -> see benchmarks)."""
    valid = sd.nbr < x.shape[0]
    rx = jnp.where(valid, ops.gather(x[:, 0], sd.nbr, masked=True) - x[:, 0:1], 0.0)
    rz = jnp.where(valid, ops.gather(x[:, 1], sd.nbr, masked=True) - x[:, 1:2], 0.0)
    ax, az = sd.r0[..., 0], sd.r0[..., 1]
    m00, m01 = jnp.sum(sd.w0 * rx * ax, 1), jnp.sum(sd.w0 * rx * az, 1)
    m10, m11 = jnp.sum(sd.w0 * rz * ax, 1), jnp.sum(sd.w0 * rz * az, 1)
    L = sd.L
    F = (m00 * L[:, 0, 0] + m01 * L[:, 1, 0], m00 * L[:, 0, 1] + m01 * L[:, 1, 1],
         m10 * L[:, 0, 0] + m11 * L[:, 1, 0], m10 * L[:, 0, 1] + m11 * L[:, 1, 1])
    return (rx, rz), F


def _stress(F, prm, plane):
    f00, f01, f10, f11 = F
    e00 = 0.5 * (f00 * f00 + f10 * f10 - 1.0)
    e11 = 0.5 * (f01 * f01 + f11 * f11 - 1.0)
    e01 = 0.5 * (f00 * f01 + f10 * f11)
    lam, mu = lame(prm, plane)
    tr = lam * (e00 + e11)
    return (e00, e01, e11), (tr + 2 * mu * e00, 2 * mu * e01, tr + 2 * mu * e11)


def strain_stress(x, sd: SolidState, prm, plane: str = "strain"):
    """(F, E, S) per particle: deformation gradient, Green-Lagrange strain, SVK second
    Piola-Kirchhoff stress (Pa), each (Ns, 2, 2)."""
    _, F = _kinematics(x, sd)
    (e00, e01, e11), (s00, s01, s11) = _stress(F, prm, plane)
    return _mat(*F), _mat(e00, e01, e01, e11), _mat(s00, s01, s01, s11)


def _pair_terms(x, sd: SolidState, model: SolidModel, prm):
    """t_ij = w0 (F S L) r0 + c_a w0 (r - F r0), as (tx, tz) each (Ns, Ks), N/m^3."""
    (rx, rz), F = _kinematics(x, sd)
    f00, f01, f10, f11 = F
    _, (s00, s01, s11) = _stress(F, prm, plane=model.plane)
    p00, p01 = f00 * s00 + f01 * s01, f00 * s01 + f01 * s11  # first Piola P = F S
    p10, p11 = f10 * s00 + f11 * s01, f10 * s01 + f11 * s11
    L = sd.L
    q00, q01 = p00 * L[:, 0, 0] + p01 * L[:, 1, 0], p00 * L[:, 0, 1] + p01 * L[:, 1, 1]
    q10, q11 = p10 * L[:, 0, 0] + p11 * L[:, 1, 0], p10 * L[:, 0, 1] + p11 * L[:, 1, 1]
    ax, az = sd.r0[..., 0], sd.r0[..., 1]
    c_a = 2 * prm.solid_art * prm.E / model.art_lattice_sum
    mx = rx - (f00[:, None] * ax + f01[:, None] * az)
    mz = rz - (f10[:, None] * ax + f11[:, None] * az)
    tx = sd.w0 * (q00[:, None] * ax + q01[:, None] * az + c_a * mx)
    tz = sd.w0 * (q10[:, None] * ax + q11[:, None] * az + c_a * mz)
    return (tx, tz), (mx, mz), c_a


def internal_acceleration(x, sd: SolidState, model: SolidModel, prm):
    """(Ns, 2) m/s^2: elastic plus zero-energy-mode acceleration, pairwise equal and opposite.

    The reaction sum_k t_ki is a gather through ``sd.rev`` (the slot of i in j's list), not a
    scatter: the reference lists are symmetric."""
    (tx, tz), _, _ = _pair_terms(x, sd, model, prm)
    back_x = jnp.take(tx.reshape(-1), sd.rev, mode="fill", fill_value=0.0)
    back_z = jnp.take(tz.reshape(-1), sd.rev, mode="fill", fill_value=0.0)
    ax = jnp.sum(tx - back_x, axis=1)
    az = jnp.sum(tz - back_z, axis=1)
    return jnp.stack([ax, az], axis=1) / prm.rho_s


def energy(x, v, sd: SolidState, model: SolidModel, prm):
    """Total energy per unit width, J/m: kinetic + strain + zero-energy-mode + gravity."""
    vol = model.ds**2
    _, E, S = strain_stress(x, sd, prm, model.plane)
    strain = 0.5 * jnp.sum(S * E)
    _, (mx, mz), c_a = _pair_terms(x, sd, model, prm)
    art = 0.5 * c_a * jnp.sum(sd.w0 * (mx**2 + mz**2))
    kin = 0.5 * prm.rho_s * jnp.sum(jnp.where(sd.fixed[:, None], 0.0, v) ** 2)
    grav = -prm.rho_s * jnp.sum(jnp.where(sd.fixed, 0.0, x[:, 0] * prm.gx + x[:, 1] * prm.gz))
    return vol * (strain + art + kin + grav)


def _kick_drift(sd: SolidState, model: SolidModel, prm, h, n: int, ext, keep=None):
    """``n`` symplectic-Euler sub-steps of ``h`` seconds with the external acceleration ``ext``
    (m/s^2, broadcast to (Ns, 2)) and, if given, the velocity factor ``keep`` per sub-step
    (damping). Returns (position, velocity)."""
    fixed = sd.fixed[:, None]

    def body(_, xv):
        x, v = xv
        v = v + h * (internal_acceleration(x, sd, model, prm) + ext)
        v = jnp.where(fixed, 0.0, v if keep is None else keep * v)
        x = jnp.where(fixed, sd.ref, x + h * v)
        return x, v

    return jax.lax.fori_loop(0, n, body, (sd.position, sd.velocity))


def substeps(sd: SolidState, model: SolidModel, prm, dt, force):
    """Advance the solid by ``dt`` (s) in ``model.n_sub`` symplectic-Euler sub-steps with the
    external ``force`` (Ns, 2) N/m held constant. Returns the new (position, velocity)."""
    gravity = jnp.stack([prm.gx, prm.gz]).astype(sd.position.dtype)
    ext = gravity + force / (prm.rho_s * model.ds**2)
    return _kick_drift(sd, model, prm, dt / model.n_sub, model.n_sub, ext)


def attached(sd: SolidState, x, v):
    """(positions, velocities) (Na, 2) of the fluid-lattice structure particles."""
    disp = jnp.sum(sd.attach_w[..., None] * (x[sd.attach_idx] - sd.ref[sd.attach_idx]), axis=1)
    vel = jnp.sum(sd.attach_w[..., None] * v[sd.attach_idx], axis=1)
    return sd.attach_ref + disp, vel


def spread(sd: SolidState, force_attached):
    """Force (Na, 2) N/m on the structure particles -> (Ns, 2) on the solid particles (the
    transpose of :func:`attached`; the total is kept exactly since each row of weights sums to 1)."""
    ns = sd.position.shape[0]
    contrib = sd.attach_w[..., None] * force_attached[:, None, :]
    return jax.ops.segment_sum(contrib.reshape(-1, 2), sd.attach_idx.reshape(-1), num_segments=ns)


def substep_courant(model: SolidModel, prm):
    """dt_s c_p / ds of the sub-steps (traced)."""
    return prm.dt / model.n_sub * p_wave_speed(prm, model.plane) / model.ds


def n_substeps(dt: float, ds: float, E: float, poisson: float, rho_s: float,
               plane: str = "strain", cfl: float = 0.2) -> int:
    """Sub-steps per fluid step so that dt_s c_p / ds <= cfl (host side)."""
    lam, mu = lame_constants(E, poisson, plane)
    cp = math.sqrt((lam + 2 * mu) / rho_s)
    return max(1, int(math.ceil(dt * cp / (cfl * ds) - 1e-9)))


# ------------------------------------------------------------------------------------------------
# fluid coupling (traced; called from the solver step)

def fluid_load(ctx, pressure_model, p, grad_p, fluid, structure, coupling):
    """Fluid force on every structure slot and the fluid-side total (docs/method.md).

    Args:
      ctx: the step's :class:`~jaxmps.pressure_models.StepContext` (pairs and weights at r*).
      pressure_model: the :class:`~jaxmps.pressure_models.PressureModel` of the run.
      p: (N,) Pa, solved pressure; grad_p: (N, 2) Pa/m, the model's gradient at every slot.
      fluid, structure: (N,) bool masks (structure = PPE-member structure particles).
      coupling: a :class:`~jaxmps.solid.coupling.Coupling`. ``Conservative``: the pair part of
        the fluid's gradient with a structure
        neighbour, d/n0 c_ij r_ij w/r^2 (:meth:`PressureModel.pair_pressure`) times the fluid
        particle's volume l0^d, is given to the structure particle, so that the structure
        receives exactly what the fluid receives from it with the sign flipped (with
        ``grad_correction`` the pair force passes through the fluid row's corrective map M_i,
        :func:`~jaxmps.pressure_models.correction_map`, as the fluid's own gradient does). ``Study``:
        each structure particle with a fluid neighbour takes -l0^d <grad p> at its own
        position (the model's gradient, p_hat included), as the study's MPS did.

    Returns:
      (force (N, 2) N/m on each slot (0 off the structure), fw (2,) N/m): fw is the force the
      fluid exerts on the structure summed pair by pair from the fluid side, in both couplings.
    """
    cfg = ctx.cfg
    vol = cfg.l0**cfg.dim
    idx = ctx.pairs.idx
    to_struct = ops.row_part(fluid, idx.shape[0])[:, None] & ops.gather(structure, idx, False)
    c = pressure_model.pair_pressure(ctx, p)
    coef = jnp.where(to_struct, (cfg.dim / cfg.n0_grad) * vol * c * ctx.w_grad / ctx.pairs.r**2,
                     0.0)
    fx, fz = coef * ctx.pairs.rc[0], coef * ctx.pairs.rc[1]
    M = correction_map(ctx)
    if M is not None:  # the fluid row feels M_i (pair force): hand the structure the same
        M = ops.row_part(M, idx.shape[0])
        fx, fz = (M[:, 0, 0, None] * fx + M[:, 0, 1, None] * fz,
                  M[:, 1, 0, None] * fx + M[:, 1, 1, None] * fz)
    fw = jnp.stack([jnp.sum(fx), jnp.sum(fz)])
    force = coupling.structure_force(ctx, fx, fz, grad_p, fluid, structure)
    return force, fw


def advance(sd: SolidState, model: SolidModel, prm, force_slots):
    """One fluid step of the solid: slot forces -> solid loads -> ``n_sub`` sub-steps.

    Args:
      force_slots: (N, 2) N/m fluid force on every ParticleState slot (only [start, stop) used).

    Returns:
      (new SolidState, structure-particle positions (Na, 2), velocities (Na, 2)).
    """
    load = spread(sd, force_slots[model.start:model.stop])
    x, v = substeps(sd, model, prm, prm.dt, load)
    xa, va = attached(sd, x, v)
    return sd.replace(position=x, velocity=v, load=load), xa, va


def settle(sd: SolidState, model: SolidModel, prm, duration: float, damping: float):
    """Static equilibrium under gravity by dynamic relaxation (host-called once, at case build).

    Runs the sub-steps for ``duration`` seconds with a velocity damping rate ``damping`` (1/s;
    about twice the lowest angular frequency damps it critically), then returns the state at
    rest at those positions: the body starts pre-stressed by its own weight instead of ringing
    about it. Returns (SolidState, final max speed in m/s, before zeroing)."""
    h = prm.dt / model.n_sub
    n = max(1, int(round(float(duration) / float(h))))
    gravity = jnp.stack([prm.gx, prm.gz]).astype(sd.position.dtype)
    run = jax.jit(lambda sd, prm: _kick_drift(sd, model, prm, h, n, gravity,
                                              keep=jnp.exp(-damping * h)))
    x, v = run(sd, prm)
    speed = float(jnp.max(jnp.sqrt(jnp.sum(v**2, axis=1))))
    return sd.replace(position=x, velocity=jnp.zeros_like(v)), speed
