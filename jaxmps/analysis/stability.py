"""Linear stability of the discrete step about a state at rest (forward-mode JAX).

A differentiable step gives its own Jacobian: ``jax.jvp`` of :func:`jaxmps.solver.step` at a
state x0 is the linear map J v of a perturbation v of the fluid's positions, velocities and PND
history. Power iteration v <- J v / |J v| then finds the step's leading eigenvalue lambda and its
mode: the perturbation that grows fastest about x0, at the rate ln|lambda| / dt (1/s), with no
chaotic base trajectory to average over (the base stays at x0).

x0 must be a fixed point of the step for the rate to mean growth about it; a lattice under gravity
is one only to within its start-up, so :func:`settle` first damps every fluid velocity after each
step, ``u <- u exp(-gamma dt)``. Damping does not stabilise a mode x'' = s^2 x (it then grows at
-gamma/2 + sqrt(gamma^2/4 + s^2), ~ s^2/gamma for gamma >> s); it slows it enough that the
start-up decays and the state comes to rest near the fixed point (read ``fixed_point_residual``).
Used by ``benchmarks/lattice_stability.py`` and ``benchmarks/still_water.py --damp``; the
still-water noise it explains is in ``docs/results/``.

Limits: the step is linearised where it is smooth. Switches (the free-surface flag, the clamp of
negative pressure, the neighbourhood minimum's choice of neighbour, collisions, the neighbour
table) are held at their state at x0, so the result is the stability of the smooth dynamics
about x0. A disordered state near a switch has no meaningful linear rate (it shows as a very
large one). Cases with prescribed wall motion are not autonomous and are refused.
"""
from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps import solver
from jaxmps.core.config import lattice_offsets, lattice_reference
from jaxmps.core.constants import G
from jaxmps.core.state import Kind, ParticleState, status_message
from jaxmps.core.validation import ConfigError

if TYPE_CHECKING:
    from jaxmps.cases.registry import Case


def _fluid(case: Case) -> jax.Array:
    return jnp.asarray(np.asarray(case.state.kind) == Kind.FLUID)


@functools.lru_cache(maxsize=16)
def damped_chunk(cfg, chunk: int):
    """Jitted ``run(state, params, keep, fluid) -> state``: ``chunk`` steps, each followed by
    ``velocity *= keep`` on the rows where ``fluid`` ((N, 1) bool) holds; ``keep`` is
    exp(-gamma dt) for a damping gamma (1/s). One compile per configuration: parameters, damping
    and mask are traced."""

    @jax.jit
    def run(s, prm, keep, fluid):
        def body(s, _):
            s = solver.step(s, prm, cfg)
            return s.replace(velocity=jnp.where(fluid, s.velocity * keep, s.velocity)), None
        return jax.lax.scan(body, s, None, length=chunk)[0]

    return run


@functools.lru_cache(maxsize=16)
def _power_step(cfg):
    """Jitted ``power(state, params, v, fluid, time_scale) -> (J v / |J v|, ln |J v|)``,
    ``step(state, params) -> (positions, status bits)`` and the perturbation's ``norm(v, fluid, time_scale)``
    (one compile per configuration)."""

    def F(state, prm, x, u, n, m):
        t = solver.step(state.replace(position=x, velocity=u, pnd=n, pnd_prev=m), prm, cfg)
        return t.position, t.velocity, t.pnd, t.pnd_prev

    def norm(v, fluid, time_scale):
        return jnp.sqrt(jnp.sum(jnp.where(fluid[:, None], v[0], 0.0) ** 2)
                        + time_scale**2 * jnp.sum(jnp.where(fluid[:, None], v[1], 0.0) ** 2)) / cfg.l0

    @jax.jit
    def power(state, prm, v, fluid, time_scale):
        x0 = (state.position, state.velocity, state.pnd, state.pnd_prev)
        w = jax.jvp(lambda *a: F(state, prm, *a), x0, v)[1]
        # walls do not move (their x, u tangents are 0), but their PND follows the fluid and
        # enters the PPE source of wall rows: the PND tangents are kept for every particle
        w = (jnp.where(fluid[:, None], w[0], 0.0), jnp.where(fluid[:, None], w[1], 0.0), w[2], w[3])
        nw = norm(w, fluid, time_scale)
        return tuple(a / nw for a in w), jnp.log(nw)

    @jax.jit
    def step(state, prm):
        t = solver.step(state, prm, cfg)
        return t.position, t.status

    return power, step, norm


def settle(case: Case, gamma: float, t: float, state: ParticleState | None = None,
           chunk: int = 100) -> ParticleState:
    """``state`` (default: the case's) after ``t`` s of steps with every fluid velocity damped by
    exp(-``gamma`` dt) after each step (gamma in 1/s), then the fluid velocities set to zero and
    the PND history to the present (n^{k-1} = n^k): a state at rest.

    Raises:
      ConfigError: the case moves walls (a paddle), or a step set a status bit.
    """
    if case.cfg.motions:
        raise ConfigError(f"case {case.name!r} moves walls: the step is not autonomous and has no "
                          "state at rest to linearise about; use a case without a paddle")
    run = damped_chunk(case.cfg, chunk)
    fluid = _fluid(case)[:, None]
    keep = jnp.exp(-gamma * case.params.dt)
    s = case.state if state is None else state
    for _ in range(max(1, int(math.ceil(t / (chunk * float(case.params.dt)) - 1e-9)))):
        s = run(s, case.params, keep, fluid)  # t rounded up to whole chunks of ``chunk`` steps
    if int(s.status):
        raise ConfigError(f"settling stopped: {status_message(int(s.status))}")
    return s.replace(velocity=jnp.where(fluid, 0.0, s.velocity), pnd_prev=s.pnd)


def leading_mode(case: Case, state: ParticleState, n_iter: int = 1000, seed: int = 0,
                 time_scale: float = 0.05) -> dict:
    """Leading eigenvalue and mode of the step's Jacobian at ``state``, by power iteration.

    The perturbation is (dx, du) on the fluid particles, positions (m) and velocities (m/s), and
    (dn, dn_prev) the PND history of every particle (IP1 reads n^k and n^{k-1}, also on wall
    rows, whose PND follows the fluid); wall and dummy positions are held. Its norm is
    sqrt(sum |dx|^2 + (time_scale)^2 sum |du|^2) / l0; the PND parts follow (functions of the
    positions after one step). Starts from random fluid displacements (``seed``). The rate is
    the leading eigenvalue's if that eigenvalue is real; for a complex pair it is their common
    growth rate and ``dx``, ``du`` are a mix of the two.

    Returns:
      dict with ``rate`` (1/s, ln|lambda| / dt averaged over the last 100 iterations),
      ``rates`` (n_iter,) per-iteration ln(|J v| / |v|) / dt, ``position`` (F, 2) m of the fluid
      particles at ``state``, ``dx`` (F, 2) and ``du`` (F, 2) the normalised mode,
      ``fixed_point_residual`` (m: max |x(t + dt) - x(t)| over fluid, how far ``state`` is from
      a fixed point; the settled lattice reads 4e-7 m at dx 0.01, against dt^2 g = 1e-5 m of free
      fall per step).

    Raises:
      ConfigError: the step at ``state`` sets a status bit (e.g. its CG does not converge).
    """
    power, step, norm = _power_step(case.cfg)
    f = _fluid(case)
    fluid = f[:, None]
    dt = float(case.params.dt)
    x0 = state.position
    x1, bits = step(state, case.params)
    if int(bits):  # a step that fails at x0 (CG not converged, overflow, ...) has no Jacobian to trust
        raise ConfigError(f"the step at the given state fails: {status_message(int(bits))}")
    residual = float(jnp.max(jnp.where(fluid, jnp.abs(x1 - x0), 0.0)))
    rng = np.random.default_rng(seed)
    v = (jnp.where(fluid, jnp.asarray(rng.standard_normal(x0.shape), x0.dtype), 0.0),
         jnp.zeros_like(state.velocity), jnp.zeros_like(state.pnd), jnp.zeros_like(state.pnd_prev))
    v = tuple(a / norm(v, f, time_scale) for a in v)
    logs = np.empty(n_iter)
    for k in range(n_iter):
        v, lg = power(state, case.params, v, f, time_scale)
        logs[k] = float(lg)
    fm = np.asarray(f)
    rates = logs / dt
    return {"rate": float(np.mean(rates[-min(100, n_iter):])), "rates": rates,
            "position": np.asarray(x0)[fm], "dx": np.asarray(v[0])[fm], "du": np.asarray(v[1])[fm],
            "fixed_point_residual": residual}


def mode_shape(mode: dict, l0: float) -> dict[str, float]:
    """Where a :func:`leading_mode` lives and what it looks like, from its displacement.

    Returns:
      dict: ``surface_rows`` (share of the mode's |dx|^2 in the three rows under the highest
      particle), ``wall_columns`` (the same in the two columns beside each side wall),
      ``horizontal`` (share of |dx|^2 in x), ``corr_x`` / ``corr_z`` (correlation of the horizontal displacement with
     the
      next particle along x / along z on the lattice: +1 / -1 is rows sliding against each other,
      -1 / -1 a checkerboard).
    """
    x, dx = mode["position"], mode["dx"]
    amp = np.sum(dx**2, axis=1)
    col = np.round((x[:, 0] - x[:, 0].min()) / l0).astype(int)
    row = np.round((x[:, 1] - x[:, 1].min()) / l0).astype(int)
    top = row > row.max() - 3
    walls = (col <= 1) | (col >= col.max() - 1)
    grid = np.full((col.max() + 1, row.max() + 1), np.nan)
    grid[col, row] = dx[:, 0]

    def corr(a, b):
        ok = ~np.isnan(a) & ~np.isnan(b)
        return float(np.corrcoef(a[ok], b[ok])[0, 1]) if ok.sum() > 2 else float("nan")

    return {"surface_rows": float(amp[top].sum() / amp.sum()),
            "wall_columns": float(amp[walls].sum() / amp.sum()),
            "horizontal": float(np.sum(dx[:, 0] ** 2) / np.sum(dx**2)),
            "corr_x": corr(grid[1:, :], grid[:-1, :]), "corr_z": corr(grid[:, 1:], grid[:, :-1])}


def rows_sliding_estimate(re_grad: float, l0: float, g: float = G, theta: float = 1.0,
                          dim: int = 2) -> dict[str, float]:
    """Growth rate of the rows-sliding mode of still water on the square lattice, from a pencil
    model of the neighbourhood-minimum gradient, without running the step.

    The gradient's one-body term theta (p_i - p_hat_i) d/n0 sum_j r_ij w/r^2 acts on a displaced
    lattice as a central repulsion between i and each neighbour, acceleration
    f(r) = (dp / rho) (d / n0) w(r) / r, with dp = p_i - p_hat_i the hydrostatic step from i to
    the top row of its neighbourhood, rho g l0 (ceil(re) - 1) (re in l0; the rows closer than
    re). Rows displaced alternately by +-u along x move apart only from the pairs an odd number
    of rows away, each with stiffness 2 [-f'(r) cos^2 phi - (f(r) / r) sin^2 phi] (phi from the x axis):
    the compression's -f/r from the pairs straight above and below against the diagonals'
    -f' cos^2. The sum K < 0 buckles at sqrt(-K). Neglected: the tank's depth and walls (the
    mode's envelope), the pressure's own response (which the step's linearisation shows plays
    no part, ``docs/results/``) and the other modes (a stable K says nothing of them).

    Args:
      re_grad: gradient radius in units of l0 (``StaticConfig.re_grad``), kernel w = re/r - 1.
      l0: particle spacing, m.
      g: gravity, m/s^2.
      theta: ``p_hat_weight``; the one-body term, and so K, scales with it.

    Returns:
      dict: ``stiffness`` K (1/s^2, negative when the lattice buckles), ``rate`` sqrt(-K) (1/s;
      0 when K >= 0), ``n0`` (the lattice's gradient number density), ``rows_up`` (ceil(re) - 1).
    """
    re = float(re_grad)
    off = lattice_offsets(re, dim, "square")
    r = np.sqrt(np.sum(off**2, axis=1))
    n0 = lattice_reference(re, dim, "square")["n0"]
    rows_up = math.ceil(re) - 1  # neighbours are strictly closer than re
    scale = g * rows_up * dim / (n0 * l0)  # (dp / rho) (d / n0) / l0^2, 1/s^2
    odd = np.abs(off[:, -1]) % 2 == 1
    r, cos2 = r[odd], (off[odd, 0] / r[odd]) ** 2
    f_over_r = re / r**3 - 1.0 / r**2   # (w / r) / r, r in l0
    df = -2.0 * re / r**3 + 1.0 / r**2  # d/dr (w / r)
    k = float(np.sum(2.0 * (-df * cos2 - f_over_r * (1.0 - cos2))))
    k *= scale * theta
    return {"stiffness": k, "rate": math.sqrt(-k) if k < 0 else 0.0, "n0": n0, "rows_up": rows_up}
