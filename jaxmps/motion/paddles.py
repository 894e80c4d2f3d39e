"""Prescribed wall motion: piston wave-maker laws and the rigid motions that move wall particles.

Two layers of strategy objects, both stateless and hashable (static arguments of the compiled
step, like the pressure models); every coefficient they read is a traced leaf of
:class:`~jaxmps.params.Params`, so a stroke or a target height can be differentiated:

- a **paddle law** (:class:`PaddleLaw`) gives the paddle position X(t) (m) and velocity U(t)
  (m/s) from ``(t, prm)``: ``goring``, ``stroke``, ``linear``, ``cycloid`` (docs/method.md);
- a **motion** (:class:`Motion`) says which particles move and how: :class:`PistonMotion`
  translates a contiguous block of particle slots ``[start, stop)`` (the paddle's wall and dummy
  layers) rigidly in x by X(t) - X(0). :func:`jaxmps.solver.step` applies every motion in
  ``StaticConfig.motions``: body particles are placed at X(t^{k+1}) before the pressure solve
  and carry U(t^{k+1}), so the paddle enters the number density (BP, IP1), the divergence of
  u* (IP2), the viscous term and the collisions with its true position and velocity.

Goring (1978) solitary-wave paddle (docs/method.md). Target wave
eta = H sech^2(k(x - ct - x0)), k = sqrt(3H / (4h^3)), c = sqrt(g (h + H)). The paddle moves with
the depth-averaged fluid velocity under the wave, dX/dt = c eta / (h + eta), which integrates to

    X(t) = (S/2) (1 + tanh chi),   chi = k (c t - X) - 3.8,   S = 2H/(kh) = sqrt(16 H h / 3),

an implicit equation for X solved with a fixed number of Newton steps on
f(X) = X - (S/2)(1 + tanh chi), f' = 1 + (S/2) k sech^2 chi. Since (S/2) k = H/h, f' lies in
[1, 1 + H/h]: f is almost linear, and Newton from X = (S/2)(1 + tanh(kct - 3.8)) reaches round-off
in 3-4 steps for every H < 0.78 h (six are taken). 3.8 = arccosh(1/sqrt(0.002)) starts the
paddle where the wave is 0.2 % of H. Duration T = (2/(kc)) (3.8 + H/h).
"""
from __future__ import annotations

import dataclasses
import enum
import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.core.params import Params
from jaxmps.core.strategy import Strategy

#: chi offset of Goring's law: the wave starts where sech^2 = 0.002.
GORING_OFFSET = 3.8


class Theory(enum.StrEnum):
    """The first-order solitary wave a paddle law reproduces (:func:`solitary_constants`)."""

    BOUSSINESQ = "boussinesq"
    RAYLEIGH = "rayleigh"


def gravity(prm: Params) -> jax.Array:
    """|g|, m/s^2, from the gravity leaves."""
    return jnp.sqrt(prm.gx**2 + prm.gz**2)


def solitary_constants(H, h, g, theory: str = "boussinesq"):
    """(k 1/m, c m/s, S m, T s) of a solitary wave of height H (m) on depth h (m).

    ``theory`` picks the first-order solution whose width the paddle reproduces, both with
    c = sqrt(g (h + H)):

    - ``"boussinesq"`` (Boussinesq 1871, the KdV wave; Goring 1978): k = sqrt(3H / (4 h^3));
    - ``"rayleigh"`` (Rayleigh 1876; the exact solitary wave of the Serre / Green-Naghdi
      equations; Guizien & Barthelemy 2002): k = sqrt(3H / (4 h^2 (h + H))), wider by
      sqrt(1 + H/h). At H/h = 0.35 it is within 1.4 % of Grimshaw's (1971) third-order width,
      where the Boussinesq wave is 18 % too narrow (docs/method.md).

    S = 2H/(kh) is the stroke that displaces the wave's volume 2H/k, and T the paddle's travel
    time. Works on floats, NumPy arrays (elementwise) and traced arrays alike.
    """
    if isinstance(H, jax.Array) or isinstance(h, jax.Array):
        sqrt = jnp.sqrt
    elif isinstance(H, np.ndarray) or isinstance(h, np.ndarray):
        sqrt = np.sqrt
    else:
        sqrt = math.sqrt
    if theory == Theory.BOUSSINESQ:
        k = sqrt(3.0 * H / (4.0 * h**3))
    elif theory == Theory.RAYLEIGH:
        k = sqrt(3.0 * H / (4.0 * h**2 * (h + H)))
    else:
        raise ValueError(f"unknown solitary-wave theory {theory!r}; valid: boussinesq, rayleigh")
    c = sqrt(g * (h + H))
    S = 2.0 * H / (k * h)
    T = 2.0 / (k * c) * (GORING_OFFSET + H / h)
    return k, c, S, T


def goring_solve(t, H, h, g, n_newton: int = 6, theory: str = "boussinesq"):
    """Goring's paddle position X(t) (m) by ``n_newton`` Newton steps, and the final residual.

    ``theory`` sets the target wave's k (:func:`solitary_constants`); (S/2) k = H/h for both, so
    the Newton iteration converges alike.

    Returns:
      (X, chi, residual): X in m, chi = k(ct - X) - 3.8, residual f(X) in m.
    """
    k, c, S, _ = solitary_constants(H, h, g, theory)
    half = 0.5 * S
    X = half * (1.0 + jnp.tanh(k * c * t - GORING_OFFSET))  # the X = 0 value of chi
    for _ in range(n_newton):  # static, tiny loop (not over particles)
        chi = k * (c * t - X) - GORING_OFFSET
        f = X - half * (1.0 + jnp.tanh(chi))
        fp = 1.0 + half * k / jnp.cosh(chi) ** 2
        X = X - f / fp
    chi = k * (c * t - X) - GORING_OFFSET
    return X, chi, X - half * (1.0 + jnp.tanh(chi))


class PaddleLaw(Strategy):
    """Base strategy: paddle position X(t) (m) and velocity U(t) (m/s) from traced parameters.

    ``position(t, prm)`` and ``velocity(t, prm)`` take a 0-d time (s) and return 0-d arrays.
    ``reads`` names the :class:`Params` leaves the law uses. ``theory`` names the solitary wave
    (:func:`solitary_constants`) the law aims at and its traces are read against; the stroke
    laws aim at none and are read against Boussinesq's.
    """

    name: str = "base"
    description: str = ""
    reads: tuple[str, ...] = ()
    theory: Theory = Theory.BOUSSINESQ

    def position(self, t, prm: Params) -> jax.Array:
        raise NotImplementedError

    def velocity(self, t, prm: Params) -> jax.Array:
        raise NotImplementedError


class Goring(PaddleLaw):
    """Goring (1978) solitary-wave paddle for target height ``paddle_H`` on depth ``paddle_h``."""

    name = "goring"
    description = "Goring (1978) solitary-wave paddle: X = (S/2)(1 + tanh chi), stroke sqrt(16Hh/3)"
    reads = ("paddle_H", "paddle_h", "gx", "gz")
    n_newton = 6

    def position(self, t, prm):
        return goring_solve(t, prm.paddle_H, prm.paddle_h, gravity(prm), self.n_newton,
                            self.theory)[0]

    def velocity(self, t, prm):
        """U = c (H/h) / (cosh^2 chi + H/h), the exact derivative of the implicit law."""
        H, h = prm.paddle_H, prm.paddle_h
        _, chi, _ = goring_solve(t, H, h, gravity(prm), self.n_newton, self.theory)
        _, c, _, _ = solitary_constants(H, h, gravity(prm), self.theory)
        return c * (H / h) / (jnp.cosh(chi) ** 2 + H / h)


class Rayleigh(Goring):
    """Guizien & Barthelemy (2002) paddle: Goring's law dX/dt = c eta / (h + eta) aimed at
    Rayleigh's (1876) solitary wave, k = sqrt(3H / (4 h^2 (h + H))), instead of Boussinesq's.

    The wider target carries sqrt(1 + H/h) times the volume (stroke sqrt(16 H (h + H) / 3) =
    Goring's sqrt(1 + H/h)) at the same peak paddle speed c H / (h + H). Guizien &
    Barthelemy found that Goring's narrower pulse loses amplitude as it propagates, and this one
    very little, for H/h from 0.05 to 0.5 (trailing waves below 3 % of H for both)."""

    name = "rayleigh"
    description = ("Guizien & Barthelemy (2002): Goring's law aimed at Rayleigh's wider wave, "
                   "k = sqrt(3H/(4h^2(h+H)))")
    theory = Theory.RAYLEIGH


class Stroke(PaddleLaw):
    """The study's eq. (17) rebuilt (docs/method.md): half-cosine ramp of stroke A in t0,
    X = (A/2)(1 - cos(pi t/t0)) for t <= t0, then A. Zero velocity at both ends, peak speed
    pi A / (2 t0) at t0/2."""

    name = "stroke"
    description = "half-cosine stroke (A/2)(1 - cos(pi t/t0)), then A"
    reads = ("paddle_A", "paddle_t0")

    def position(self, t, prm):
        s = jnp.clip(t / prm.paddle_t0, 0.0, 1.0)
        return 0.5 * prm.paddle_A * (1.0 - jnp.cos(jnp.pi * s))

    def velocity(self, t, prm):
        s = t / prm.paddle_t0
        u = 0.5 * jnp.pi * prm.paddle_A / prm.paddle_t0 * jnp.sin(jnp.pi * s)
        return jnp.where((s >= 0) & (s <= 1), u, 0.0)


class Linear(PaddleLaw):
    """Constant speed (docs/method.md): X = A t/t0 for t <= t0, then A. The velocity
    jumps at both ends (an impulsive start)."""

    name = "linear"
    description = "constant speed A/t0 for t <= t0, then at rest at A"
    reads = ("paddle_A", "paddle_t0")

    def position(self, t, prm):
        return prm.paddle_A * jnp.clip(t / prm.paddle_t0, 0.0, 1.0)

    def velocity(self, t, prm):
        s = t / prm.paddle_t0
        return jnp.where((s >= 0) & (s < 1), prm.paddle_A / prm.paddle_t0, 0.0)


class Cycloid(PaddleLaw):
    """Cycloid (docs/method.md): X = A [s - sin(2 pi s)/(2 pi)], s = t/t0 <= 1, then A.
    Velocity and acceleration vanish at both ends; peak speed 2 A / t0."""

    name = "cycloid"
    description = "cycloid A[t/t0 - sin(2 pi t/t0)/(2 pi)], then A"
    reads = ("paddle_A", "paddle_t0")

    def position(self, t, prm):
        s = jnp.clip(t / prm.paddle_t0, 0.0, 1.0)
        return prm.paddle_A * (s - jnp.sin(2 * jnp.pi * s) / (2 * jnp.pi))

    def velocity(self, t, prm):
        s = t / prm.paddle_t0
        u = prm.paddle_A / prm.paddle_t0 * (1.0 - jnp.cos(2 * jnp.pi * s))
        return jnp.where((s >= 0) & (s <= 1), u, 0.0)


LAWS: dict[str, PaddleLaw] = {law.name: law for law in (Goring(), Rayleigh(), Stroke(), Linear(),
                                                          Cycloid())}
#: the laws aimed at a target height H (the others take a stroke A and duration t0)
SOLITARY_LAWS = tuple(name for name, law in LAWS.items() if isinstance(law, Goring))


def get_law(name: str) -> PaddleLaw:
    try:
        return LAWS[name]
    except KeyError:
        raise ValueError(f"unknown paddle law {name!r}; valid: {', '.join(LAWS)}") from None


def peak_speed(law: str, H: float, h: float, A: float, t0: float, g: float = 9.81) -> float:
    """Largest paddle speed of a law, m/s (host-side, for the a-priori Courant check)."""
    if law in SOLITARY_LAWS:
        _, c, _, _ = solitary_constants(H, h, g)
        return c * H / (h + H)
    return {"stroke": 0.5 * math.pi * A / t0, "linear": A / t0, "cycloid": 2.0 * A / t0}[law]


class Motion:
    """Base strategy of a prescribed rigid motion of a block of particle slots.

    Contract: ``mask(n)`` (n,) bool of the moving slots; ``displacement(t, prm)`` (2,) m from the
    rest position; ``velocity(t, prm)`` (2,) m/s. Hashable (a static argument).
    """

    def mask(self, n: int) -> jax.Array:
        raise NotImplementedError

    def displacement(self, t, prm: Params) -> jax.Array:
        raise NotImplementedError

    def velocity(self, t, prm: Params) -> jax.Array:
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class PistonMotion(Motion):
    """Rigid translation in x of slots ``[start, stop)`` by X(t) - X(0) of ``law``.

    Attributes:
      law: a :class:`PaddleLaw`.
      start, stop: the block of particle slots that moves (the paddle's wall and dummy layers;
        the case builder places them contiguously).
    """

    law: PaddleLaw
    start: int
    stop: int

    def mask(self, n: int) -> jax.Array:
        i = jnp.arange(n)
        return (i >= self.start) & (i < self.stop)

    def displacement(self, t, prm):
        t0 = jnp.zeros_like(t)
        dx = self.law.position(t, prm) - self.law.position(t0, prm)
        return jnp.stack([dx, jnp.zeros_like(dx)])

    def velocity(self, t, prm):
        u = self.law.velocity(t, prm)
        return jnp.stack([u, jnp.zeros_like(u)])
