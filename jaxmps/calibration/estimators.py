"""Gradient estimators for statistics of chaotic rollouts: which derivative a calibration follows.

Through a violent impact the trace of one rollout depends on the coefficients chaotically: the
exact derivative of a loss through the whole horizon grows like exp(lambda t) (lambda the flow's
finite-time Lyapunov exponent) and says nothing about how the coefficients move the *mean*
response, which is what a fit to measurements needs (Lea, Allen & Haine 2000, Tellus 52A:523:
the sensitivity of a long-time average of a chaotic system is not the derivative of any one
finite trajectory). Three strategies, each combined with an ensemble of :class:`Realisations`:

- :class:`Exact`: the derivative of each realisation's loss through the whole rollout (right for
  flows that are not chaotic over the horizon, e.g. a hydrostatic start-up or a short window);
- :class:`Windowed`: multiple shooting without continuity constraints. The rollout is cut into
  windows of ``window_steps``; the state entering each window is held fixed, so each trace sample
  carries only its sensitivity within its own window, and the loss's derivative is the sum of
  the windows' contributions. The values (and the loss) are those of the uncut rollout. The
  estimator keeps the direct effect of the coefficients on the pressure (what a0/a1, gamma/c
  act on within a few steps) and drops the chaotic long-range part; its bias shrinks as the
  window grows and its variance grows with it, so the window is chosen near the flow's Lyapunov
  time (``docs/results/calibration.md``);
- :class:`Differences`: central differences of the ensemble-mean loss with a finite step, the
  gradient of the loss smoothed over the step (forward runs only; the default).

Averaging over realisations (the same run with its time step jittered by a few per cent, and/or
the fluid lattice perturbed by a small fraction of dx) turns the estimate into one of the gradient
of the *ensemble-mean* loss.
"""
from __future__ import annotations

import abc
import dataclasses
import enum
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.core.state import Kind, ParticleState
from jaxmps.core.validation import ConfigError
from jaxmps.run.ensemble import realisation_steps


class Combine(enum.StrEnum):
    """How a loss combines the realisations."""

    MEAN_LOSS = "mean_loss"      #: the mean of each realisation's loss against the reference
    LOSS_OF_MEAN = "loss_of_mean"  #: the loss of the realisations' mean trace (on the nominal grid)


@dataclasses.dataclass(frozen=True)
class Realisations:
    """An ensemble of realisations of one run: the same flow, each with its own chaotic noise.

    Attributes:
      n: number of realisations (1 = the run itself).
      spread: the realisations' time steps cover dt (1 +- spread/2) evenly (in (0, 0.2]; 2 % by
        default leaves the physics alone, see :func:`~jaxmps.run.ensemble.realisation_steps`).
      perturb: rms displacement of every fluid particle at the start, as a fraction of dx
        (0 = none; at most 0.05). Gives realisations of one time step their own noise.
      seed: of the perturbation.
      combine: :class:`Combine`. The mean of the losses also rewards coefficients whose
        realisations scatter less (E (m - ref)^2 = (E m - ref)^2 + Var m); the loss of the mean
        trace keeps 1/R of that scatter term, at the price of a loss that is not a mean over
        independent runs.
    """

    n: int = 1
    spread: float = 0.02
    perturb: float = 0.0
    seed: int = 0
    combine: Combine = Combine.MEAN_LOSS

    def __post_init__(self):
        object.__setattr__(self, "combine", Combine(self.combine))
        if int(self.n) != self.n or self.n < 1:
            raise ConfigError(f"{self.n} realisations: need a whole number >= 1")
        if not 0.0 <= self.perturb <= 0.05:
            raise ConfigError(f"perturb {self.perturb:g}: the start perturbation is a fraction of "
                              f"dx in [0, 0.05] (1e-3 seeds the noise without moving the flow)")
        realisation_steps(1.0, 1, self.spread)  # checks the spread

    def steps(self, dt: float) -> np.ndarray:
        """(n,) s, each realisation's time step."""
        return np.asarray(realisation_steps(dt, self.n, self.spread))

    def states(self, state: ParticleState, dx: float) -> ParticleState | None:
        """(n, ...) stacked start states with perturbed fluid positions, or None (no
        perturbation: every realisation starts from ``state``)."""
        if self.perturb == 0.0:
            return None
        fluid = (state.kind == Kind.FLUID) & state.active
        noise = jax.random.normal(jax.random.PRNGKey(self.seed), (self.n,) + state.position.shape,
                                  state.position.dtype) * (self.perturb * dx / np.sqrt(2.0))
        pos = state.position[None] + jnp.where(fluid[None, :, None], noise, 0.0)
        stack = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (self.n,) + jnp.shape(a)), state)
        return stack.replace(position=pos)

    def describe(self) -> dict:
        return {**dataclasses.asdict(self), "combine": str(self.combine)}


class Estimator(abc.ABC):
    """A gradient estimator: the window (steps) at which the rollout's gradient is cut, or None,
    the realisations it averages over, and how it turns a loss into a value and a gradient."""

    realisations: Realisations

    #: the name of a ``vmap`` axis the estimator puts around the ensemble (None: none), so that
    #: the rollout's neighbour-rebuild decisions are shared over it too (``StaticConfig.batch_axis``)
    outer_axis = None

    def value_and_grad(self, f: Callable) -> Callable:
        """``f(x, *inputs) -> (loss, aux)`` (x: name -> 0-d variable) to ``vg(x, *inputs) ->
        ((loss, aux), gradient)``; reverse mode through the (cut) rollout by default."""
        return jax.value_and_grad(f, has_aux=True)

    @property
    @abc.abstractmethod
    def window(self) -> int | None:
        """Steps per window of independent sensitivities; None = through the whole rollout."""

    def window_for(self, n_steps: int) -> int | None:
        """The window for a rollout of ``n_steps`` (None when one window covers it)."""
        w = self.window
        return None if w is None or w >= n_steps else w

    def describe(self) -> dict:
        """The settings, for the report."""
        return {"estimator": type(self).__name__.lower(), "window_steps": self.window,
                "realisations": self.realisations.describe()}


@dataclasses.dataclass(frozen=True)
class Exact(Estimator):
    """The exact derivative of each realisation's loss through the whole rollout."""

    realisations: Realisations = Realisations()

    @property
    def window(self) -> None:
        return None


@dataclasses.dataclass(frozen=True)
class Windowed(Estimator):
    """Windowed sensitivities over ``window_steps``, averaged over ``realisations``."""

    window_steps: int = 50
    realisations: Realisations = Realisations(n=4)

    def __post_init__(self):
        if int(self.window_steps) != self.window_steps or self.window_steps < 1:
            raise ConfigError(f"window_steps={self.window_steps}: need a whole number of steps "
                              f">= 1 (about the flow's Lyapunov time, e.g. 50 at dt = 1e-3 s)")

    @property
    def window(self) -> int:
        return int(self.window_steps)


@dataclasses.dataclass(frozen=True)
class Differences(Estimator):
    """Central differences of the ensemble-mean loss, ``(L(x + h e_k) - L(x - h e_k)) / 2h`` along
    each unconstrained variable (``h`` = ``step``; in a calibration the variables are the logits
    of the bounds, so h = 0.1 moves a coefficient by about 10 % of its distance to the nearer
    bound), every realisation run at all 2P + 1 points in one batch.

    A forward-only estimator of the gradient of the loss *smoothed over the step and the
    realisations*: it neither explodes nor loses the slow response of the flow to the
    coefficients, which the windowed sensitivities do when the tangent dynamics grow faster than
    the flow responds (``docs/results/calibration.md``). Cost per iteration: (2P + 1) R forward
    rollouts and no reverse pass (memory of a forward run). The finite step is a smoothing scale
    (Spall 1992, IEEE TAC 37:332, for the simultaneous-perturbation form; here the coordinate
    form, exact for P <= 3 coefficients at the same cost order)."""

    step: float = 0.1
    realisations: Realisations = Realisations(n=4)
    outer_axis = "points"

    def __post_init__(self):
        if not 0.0 < self.step <= 1.0:
            raise ConfigError(f"step={self.step:g}: the difference step in logit units must lie "
                              f"in (0, 1] (0.1 moves a coefficient by about 10 %)")

    @property
    def window(self) -> None:
        return None

    def value_and_grad(self, f: Callable) -> Callable:
        h = float(self.step)

        def vg(x, *inputs):
            names = sorted(x)
            p = len(names)
            offsets = np.concatenate([np.zeros((1, p)), h * np.eye(p), -h * np.eye(p)])
            xs = {k: x[k] + jnp.asarray(offsets[:, i], x[k].dtype) for i, k in enumerate(names)}
            vals, aux = jax.vmap(lambda xx: f(xx, *inputs), axis_name=self.outer_axis)(xs)
            grad = {k: (vals[1 + i] - vals[1 + p + i]) / (2.0 * h) for i, k in enumerate(names)}
            members, traces = aux
            # a failure at any point spoils the differences: OR the status bits over the points
            status = functools.reduce(jnp.bitwise_or, [traces["status"][m] for m in range(2 * p + 1)])
            centre = jax.tree_util.tree_map(lambda a: a[0], traces)
            return (vals[0], (members[0], {**centre, "status": status})), grad

        return vg

    def describe(self) -> dict:
        return {**super().describe(), "step": self.step}


def default_estimator() -> Estimator:
    """The estimator of :func:`~jaxmps.calibration.calibrate` when none is given: central
    differences (step 0.1 in logits) of the mean loss over 4 realisations, the one whose
    direction held through a dam-break impact for both IP1 and IP2
    (``docs/results/calibration.md``)."""
    return Differences()
