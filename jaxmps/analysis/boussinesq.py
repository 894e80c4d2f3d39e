"""An ideal-fluid reference for the flat flume: Peregrine's (1967) Boussinesq equations, or the
fully nonlinear Serre / Green-Naghdi equations, driven by the paddle's own motion.

The MPS gauges are compared with first-order solitary-wave theory (``flume.wave_metrics``),
which says what a steady wave of height H does far from the paddle. What the same paddle
motion makes in an ideal fluid between two gauges near it is another question: the wave is
still forming there, and the matched-filter arrival time reads a pulse that is not exactly
the theory's. This module answers it with a weakly nonlinear, weakly dispersive model that
carries the same order as the theory (Peregrine 1967, flat bed of depth h)::

    eta_t + ((h + eta) u)_x = 0
    u_t + u u_x + g eta_x = (h^2 / 3) u_xxt

(u the depth-averaged velocity; its solitary wave has c = sqrt(g h)(1 + H/(2h)) to first order,
as sqrt(g(h + H)) has), on a grid that follows the paddle: x = X(t) + xi (L - X(t)) / L, xi in
[0, L] (an arbitrary Lagrangian-Eulerian map, so the paddle face is a grid face for any stroke).
Mass is conservative on that grid: each cell's water (h + eta) dx changes only by the fluxes
(h + eta)(u - v_grid) through its faces, and both end faces carry none, so the volume is kept to
round-off. Staggered grid (eta at cells, u at faces), second-order differences, classical RK4.
No viscosity, no breaking: valid while H/h stays well below the breaking limit.

``equations="serre"`` keeps the full nonlinearity of the dispersive term (Serre 1953; Green &
Naghdi 1976; flat bed, D = h + eta)::

    u_t + u u_x + g eta_x = (1 / (3 D)) (D^3 (u_xt + u u_xx - u_x^2))_x

whose solitary wave is Rayleigh's (1876), eta = H sech^2(k(x - ct)) with
k = sqrt(3H / (4 h^2 (h + H))) and c = sqrt(g (h + H)) exactly, at every height. Peregrine's
equations are its linearisation in the dispersive term and carry Boussinesq's narrower wave.
The difference matters at the study's heights: at H/h = 0.35 Goring's paddle (aimed at
Boussinesq's wave) makes a Serre wave that is 4.9 % low at 2 m and still falling, where the
rayleigh law's stays within 0.1 % of H (``tests/test_boussinesq.py``).
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from jaxmps.analysis.waves import smooth
from jaxmps.core.constants import G

#: the model equations :func:`flume` can run
EQUATIONS = ("peregrine", "serre")


def _paddle_motion(t_paddle, x_paddle, window: float):
    """Interpolants X(t), U(t), A(t) (m, m/s, m/s^2) of a sampled paddle record (zero before it).

    The record is differentiated twice, which multiplies its round-off by 1/dt^2 (a float32
    record sampled every 1 ms: ~1e-2 m/s^2 against a Goring paddle's peak ~0.3 m/s^2), so U and
    A are moving averages over ``window`` s; a paddle law varies over ~1/(kc) ~ 0.5 s."""
    tp, xp = np.asarray(t_paddle, float), np.asarray(x_paddle, float)
    if tp[0] > 0.0:  # at rest before the record: X(0) = 0
        tp, xp = np.concatenate([[0.0], tp]), np.concatenate([[0.0], xp])
    if abs(xp[0]) > 1e-9 * max(1.0, float(np.max(np.abs(xp)))) or np.any(np.diff(tp) <= 0):
        raise ValueError("the paddle record must start from rest (X = 0 at t = 0, as jaxmps's "
                         "PistonMotion X(t) - X(0)) on increasing times")
    up = smooth(tp, np.gradient(xp, tp), window)
    ap = smooth(tp, np.gradient(up, tp), window)
    return (lambda t: np.interp(t, tp, xp), lambda t: np.interp(t, tp, up),
            lambda t: np.interp(t, tp, ap))


def flume(t_paddle, x_paddle, h: float, length: float, gauges, t_end: float,
          dx: float = 0.01, cfl: float = 0.25, sample: float = 1e-3, window: float = 0.01,
          g: float = G, equations: str = "peregrine") -> dict:
    """Surface elevation at the gauges of a flat flume driven by a paddle record.
    Long by design: one explicit scheme (grid, paddle boundary, time stepping, gauge
    sampling) that reads best in one piece.

    Args:
      t_paddle, x_paddle: (P,) the paddle face's displacement from rest X(t), m, at increasing,
        evenly spaced times, s (e.g. the MPS run's ``paddle_x`` probe): X = 0 at t = 0, or the
        record starts one spacing after t = 0 and the paddle is at rest before it.
      h: still-water depth, m. length: rest distance from the paddle face to the end wall, m.
      gauges: (G,) gauge positions, m from the paddle's rest face (as the MPS probes').
      t_end: simulated time, s. dx: grid spacing at rest, m. cfl: sqrt(g h) dt / dx.
      sample: output sampling interval, s. window: smoothing of the record's velocity and
        acceleration, s (:func:`_paddle_motion`).
      equations: ``"peregrine"`` (weakly nonlinear, the module's default) or ``"serre"`` (the
        fully nonlinear Serre / Green-Naghdi equations, :data:`EQUATIONS`).

    Returns:
      dict with ``t`` (T,) s, ``eta`` (G, T) m at the gauges, ``volume`` (T,) the water's
      volume per unit width minus h * length (m^2: the paddle's displaced volume h X is
      carried by the wave, so this stays 0 to round-off), and ``paddle`` (T,) X(t), m.
    """
    if equations not in EQUATIONS:
        raise ValueError(f"unknown equations {equations!r}; valid: {', '.join(EQUATIONS)}")
    serre = equations == "serre"
    X, U, A = _paddle_motion(t_paddle, x_paddle, window)
    n = int(round(length / dx))
    xi_c = (np.arange(n) + 0.5) * (length / n)    # cell centres on the reference grid
    xi_f = np.arange(n + 1) * (length / n)        # faces
    gauges = np.asarray(gauges, float)
    dt = cfl * (length / n) / np.sqrt(g * h)
    steps = int(np.ceil(t_end / dt))
    every = max(1, int(round(sample / dt)))
    d_xi = length / n
    m = np.full(n, h * d_xi)                      # water per cell (h + eta) dx, m^2
    u = np.zeros(n + 1)
    a = h * h / 3.0

    def rhs(m, u, t):
        Xt, Ut, At = X(t), U(t), A(t)
        ddx = d_xi * (length - Xt) / length       # physical cell width at t
        vg = Ut * (1.0 - xi_f / length)            # grid velocity at the faces
        D = m / ddx
        Df = np.empty(n + 1)
        Df[1:-1] = 0.5 * (D[1:] + D[:-1])
        Df[0], Df[-1] = D[0], D[-1]
        flux = Df * (u - vg)
        flux[0] = flux[-1] = 0.0                   # the paddle and the end wall are grid faces
        dm = -(flux[1:] - flux[:-1])
        eta = D - h
        ux = np.empty(n + 1)
        ux[1:-1] = (u[2:] - u[:-2]) / (2 * ddx)
        ux[0] = (u[1] - u[0]) / ddx
        ux[-1] = (u[-1] - u[-2]) / ddx
        # Eulerian acceleration w = u_t|x at interior faces: (1 - a d_xx) w = -u u_x - g eta_x
        w0 = At - u[0] * ux[0]                     # the paddle face moves with the fluid
        r = -u[1:-1] * ux[1:-1] - g * (eta[1:] - eta[:-1]) / ddx
        if serre:
            # w - (D^3 w_x)_x / (3 D) = ... + (D^3 (u u_xx - u_x^2))_x / (3 D): D^3 at the cells,
            # between the faces where w lives (a conservative three-point operator)
            uxx = np.zeros(n + 1)
            uxx[1:-1] = (u[2:] - 2.0 * u[1:-1] + u[:-2]) / ddx**2
            q = u * uxx - ux**2
            D3 = D**3
            r += (D3[1:] * 0.5 * (q[2:] + q[1:-1]) - D3[:-1] * 0.5 * (q[1:-1] + q[:-2])) / (
                3.0 * Df[1:-1] * ddx)
            lo, hi = D3[:-1] / (3.0 * Df[1:-1] * ddx**2), D3[1:] / (3.0 * Df[1:-1] * ddx**2)
        else:
            lo = hi = np.full(n - 1, a / ddx**2)
        r[0] += lo[0] * w0                         # end wall: w = 0
        band = np.zeros((3, n - 1))
        band[0, 1:] = -hi[:-1]
        band[1] = 1.0 + lo + hi
        band[2, :-1] = -lo[1:]
        w = np.zeros(n + 1)
        w[1:-1] = solve_banded((1, 1), band, r)
        w[0] = w0
        du = w + vg * ux                           # d/dt at fixed xi
        return dm, du

    ts, out, vol, pad = [], [], [], []
    t = 0.0
    for i in range(steps + 1):
        if i % every == 0:
            Xt = X(t)
            ddx = d_xi * (length - Xt) / length
            xc = Xt + xi_c * (length - Xt) / length
            ts.append(t)
            out.append(np.interp(gauges, xc, m / ddx - h))
            vol.append(float(np.sum(m)) - h * length)
            pad.append(Xt)
        if i == steps:
            break
        k1 = rhs(m, u, t)
        k2 = rhs(m + 0.5 * dt * k1[0], u + 0.5 * dt * k1[1], t + 0.5 * dt)
        k3 = rhs(m + 0.5 * dt * k2[0], u + 0.5 * dt * k2[1], t + 0.5 * dt)
        k4 = rhs(m + dt * k3[0], u + dt * k3[1], t + dt)
        m = m + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        u = u + dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        t += dt
        u[0], u[-1] = U(t), 0.0
    return {"t": np.array(ts), "eta": np.array(out).T, "volume": np.array(vol),
            "paddle": np.array(pad)}
