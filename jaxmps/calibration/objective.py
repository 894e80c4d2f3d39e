"""The calibration objective: the mean over realisations of the loss of a rollout, as a compiled
function of the coefficients, with the gradient of its :class:`~jaxmps.calibration.estimators.
Estimator`.

:func:`setup` does the host work once (each realisation's time grid, the references on it, the
stacked inputs); :func:`compiled_loss` is cached on everything static, so calibrations, loss
slices and studies with the same case structure share one compilation. :class:`Objective` binds
the two for direct use: ``obj(values) -> (loss, gradient, per-realisation losses)``.
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.calibration.bounds import constrain, make_bounds
from jaxmps.calibration.errors import RolloutFailed
from jaxmps.calibration.estimators import Combine, Differences, Estimator, Exact
from jaxmps.calibration.loss import as_losses, total
from jaxmps.core.params import Params
from jaxmps.core.validation import ConfigError
from jaxmps.run.ensemble import grid

AXIS = "realisations"


@dataclasses.dataclass(frozen=True)
class Setup:
    """The static key of :func:`compiled_loss` and its traced inputs.

    Attributes:
      key: hashable (cfg, probes, targets, statics, fit, n_steps, chunk, window, batched_state,
        the estimator's outer vmap axis).
      states: (R, ...) stacked start states, or the single start state (``batched_state`` False).
      bases: ``Params`` with (R,) leaves: the realisations' coefficients (their own dt).
      data: ``members``: per loss term, the (R, ...) stacked arrays of :meth:`TraceLoss.data`;
        ``nominal``: the same on the nominal grid; ``times`` (R, T) and ``nominal_times`` (T,).
      times: (R, T) s, each realisation's sample times; nominal: (T,) s at the base dt.
    """

    key: tuple
    states: object
    bases: Params
    data: tuple
    times: np.ndarray
    nominal: np.ndarray


def setup(case, loss, fit: Sequence[str], n_steps: int, estimator: Estimator, *,
          base: Params | None = None, chunk: int = 16) -> Setup:
    """Everything host-side of the objective of ``case`` (see :class:`Setup`)."""
    losses = as_losses(loss)
    base = case.params if base is None else base
    dt = float(base.dt)
    steps = estimator.realisations.steps(dt)
    bases, _ = grid(base, dt=steps)
    t0 = float(case.state.time)
    k = np.arange(1, n_steps + 1)
    times = t0 + steps[:, None] * k[None, :]
    statics = tuple(ls.static(dt) for ls in losses)
    nominal = t0 + dt * k
    members = tuple(
        jax.tree_util.tree_map(lambda *a: jnp.stack(a),
                               *[ls.data(tr, st) for tr in times])
        for ls, st in zip(losses, statics))
    data = {"members": members, "times": jnp.asarray(times), "nominal_times": jnp.asarray(nominal),
            "nominal": tuple(ls.data(nominal, st) for ls, st in zip(losses, statics))}
    states = estimator.realisations.states(case.state, float(case.cfg.l0))
    key = (case.cfg, case.probes, tuple(ls.probe for ls in losses), statics, tuple(fit), n_steps,
           chunk, estimator.window_for(n_steps), states is not None, estimator.outer_axis,
           estimator.realisations.combine)
    return Setup(key, case.state if states is None else states, bases, data, times, nominal)


def _member(key: tuple):
    """``(one, in_axes)``: the loss of one realisation and the ``vmap`` axes of its inputs."""
    from jaxmps.run.driver import rollout_static

    cfg, probes, targets, statics, fit, n_steps, chunk, window, batched_state, outer, _ = key
    # realisations (and the estimator's outer batch, if any) rebuild neighbour lists together
    cfg_b = cfg.replace(batch_axis=AXIS if outer is None else (outer, AXIS))

    def one(values, state, base, data):
        traces = rollout_static(cfg_b, probes, state, base.replace(**values), n_steps,
                                chunk=chunk, window=window)
        return total(traces, targets, statics, data), traces

    return one, (None, 0 if batched_state else None, 0, 0)


def mean_traces(traces: dict, targets, times, nominal) -> dict:
    """The realisations' mean of each target probe (R, T) -> (T,), each interpolated onto the
    (T,) ``nominal`` grid from its own row of the (R, T) ``times`` (their steps differ by a few
    per cent); traced or on the host."""
    return {p: jnp.mean(jax.vmap(lambda t, v: jnp.interp(nominal, t, v))(times, traces[p]), axis=0)
            for p in dict.fromkeys(targets)}


@functools.lru_cache(maxsize=32)
def compiled_loss(key: tuple):
    """``f(values, states, bases, data) -> (mean loss, (per-realisation losses, traces))``, jitted
    and differentiable in ``values`` (name -> 0-d coefficient); ``traces`` have a leading
    realisation axis. The gradient of ``f`` is the estimator's (windows cut by
    :func:`~jaxmps.run.driver.rollout_static`)."""
    one, in_axes = _member(key)
    targets, statics, combine = key[2], key[3], key[-1]

    def f(values, states, bases, data):
        vals, traces = jax.vmap(one, in_axes=in_axes, axis_name=AXIS)(
            values, states, bases, data["members"])
        if combine == Combine.LOSS_OF_MEAN:
            mean = mean_traces(traces, targets, data["times"], data["nominal_times"])
            return total(mean, targets, statics, data["nominal"]), (vals, traces)
        return jnp.mean(vals), (vals, traces)

    return jax.jit(f)


@functools.lru_cache(maxsize=32)
def compiled_value(key: tuple):
    """:func:`compiled_loss` callable on its own: where the key names an estimator's outer
    ``vmap`` axis, the call is wrapped in a batch of one along it."""
    f, outer = compiled_loss(key), key[-1]
    if outer is None:
        return f

    def g(values, *inputs):
        one = jax.tree_util.tree_map(lambda a: a[None], values)
        out = jax.vmap(lambda v: f(v, *inputs), axis_name=outer)(one)
        return jax.tree_util.tree_map(lambda a: a[0], out)

    return jax.jit(g)


@functools.lru_cache(maxsize=32)
def compiled_members(key: tuple):
    """``g(values, states, bases, data) -> (losses (R,), gradients name -> (R,))``: each
    realisation's loss and estimated gradient (their means are :func:`compiled_loss`'s), for
    the bias and variance of an estimator against the ensemble size."""
    one, in_axes = _member(key)

    def vg(v, s, b, d):
        (val, traces), g = jax.value_and_grad(one, has_aux=True)(v, s, b, d)
        return val, traces["status"][-1], g

    members = jax.vmap(vg, in_axes=in_axes, axis_name=AXIS)
    return jax.jit(lambda v, s, b, d: members(v, s, b, d["members"]))


#: how many times an objective grows its neighbour capacities before giving up
MAX_GROWTH = 4


def growable(status) -> int:
    """The overflow bits of (R,) final ``status`` that growing the capacities cures, or 0 when
    there are none or other failures are among them."""
    from jaxmps.core.state import GROWABLE

    bits = int(np.bitwise_or.reduce(np.asarray(status).ravel()))
    return bits & GROWABLE if bits and not bits & ~GROWABLE else 0


def grown_case(case, status):
    """``case`` with the capacities named by the overflow bits of ``status`` grown 1.5x (the
    capacities are static inside a compiled rollout; the host grows them and compiles again)."""
    from jaxmps.cases.registry import regrow

    cfg, state = regrow(case.cfg, case.state, growable(status))
    return dataclasses.replace(case, cfg=cfg, state=state)


def check_status(status, values: dict) -> None:
    """Raise :class:`RolloutFailed` naming the cause when any realisation's final status bits
    (``status``, (R,)) are set: its steps after the failure were skipped, so its loss and
    gradient would be silently wrong."""
    from jaxmps.core.state import status_message

    bits = int(np.bitwise_or.reduce(np.asarray(status).ravel()))
    if bits:
        failed = int(np.sum(np.asarray(status) != 0))
        raise RolloutFailed(f"{failed} of {np.size(status)} realisation(s) fail at "
                            f"{ {k: float(v) for k, v in values.items()} }: {status_message(bits)}")


class Objective:
    """The objective of a calibration as a function of coefficient values.

    ``obj = Objective(case, loss, ("a0", "a1"), n_steps, estimator=Windowed())``, then
    ``loss, grad, members = obj({"a0": 0.1, "a1": 0.9})``: the ensemble-mean loss, the estimated
    gradient (name -> float) and the (R,) per-realisation losses; ``obj.value(values)`` evaluates
    the loss alone (forward only), ``obj.traces(values)`` the (R, T) traces."""

    def __init__(self, case, loss, fit: Sequence[str], n_steps: int, *,
                 estimator: Estimator | None = None, base: Params | None = None, chunk: int = 16,
                 bounds: dict[str, tuple[float, float]] | None = None):
        self.fit = tuple(fit)
        self.estimator = estimator or Exact()
        self.base = case.params if base is None else base
        self.bounds = make_bounds(self.fit, bounds)
        self._spec = (loss, n_steps, chunk)
        self._build(case)

    def _build(self, case):
        loss, n_steps, chunk = self._spec
        self.case = case
        self.parts = setup(case, loss, self.fit, n_steps, self.estimator, base=self.base,
                           chunk=chunk)
        #: the compiled ``f(values, *inputs) -> (loss, (losses, traces))`` (:func:`compiled_value`)
        self.function = compiled_value(self.parts.key)
        fit, bnd, f = self.fit, self.bounds, compiled_loss(self.parts.key)
        # the estimator acts on the unconstrained variables, as in a calibration
        self._vg = jax.jit(self.estimator.value_and_grad(
            lambda z, states, bases, data: f(constrain(z, fit, bnd, bases), states, bases, data)))

    def _run(self, run, values):
        """``run()`` -> (result, (R,) final status), again on grown capacities after an overflow
        (at most :data:`MAX_GROWTH` times); raises :class:`RolloutFailed` on any other failure."""
        for attempt in range(MAX_GROWTH + 1):
            out, status = run()
            if not growable(status) or attempt == MAX_GROWTH:
                check_status(status, values)
                return out
            self._build(grown_case(self.case, status))

    def coefficients(self, values: dict) -> dict:
        """``values`` (name -> number) as the 0-d arrays ``function`` takes."""
        return {k: jnp.asarray(values[k], getattr(self.base, k).dtype) for k in self.fit}

    @property
    def inputs(self) -> tuple:
        """(states, bases, data): the traced inputs of ``function`` after the coefficients."""
        p = self.parts
        return p.states, p.bases, p.data

    def __call__(self, values: dict) -> tuple[float, dict[str, float], np.ndarray]:
        z = {k: jnp.asarray(self.bounds[k].inverse(values[k]), getattr(self.base, k).dtype)
             for k in self.fit}

        def run():
            (val, (vals, traces)), g = self._vg(z, *self.inputs)
            return (val, vals, g), traces["status"][:, -1]

        val, vals, g = self._run(run, values)
        grad = {k: float(g[k] / self.bounds[k].derivative(z[k])) for k in self.fit}  # dL/dv
        return float(val), grad, np.asarray(vals)

    def members(self, values: dict) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Each realisation's loss (R,) and reverse-mode gradient (name -> (R,)) under the
        estimator's window (a :class:`Differences` estimator differences the mean only)."""
        if isinstance(self.estimator, Differences):
            raise ConfigError(f"{type(self.estimator).__name__} has no per-realisation gradients: "
                              f"evaluate one Objective per realisation set instead")

        def run():
            vals, status, g = compiled_members(self.parts.key)(self.coefficients(values), *self.inputs)
            return (vals, g), status

        vals, g = self._run(run, values)
        return np.asarray(vals), {k: np.asarray(v) for k, v in g.items()}

    def value(self, values: dict) -> float:
        """The ensemble-mean loss (forward only)."""
        def run():
            val, (_, traces) = self.function(self.coefficients(values), *self.inputs)
            return val, traces["status"][:, -1]

        return float(self._run(run, values))

    def traces(self, values: dict) -> dict:
        """Every realisation's traces (name -> (R, T, ...)), status included (not checked)."""
        return self.function(self.coefficients(values), *self.inputs)[1][1]


__all__ = ["AXIS", "MAX_GROWTH", "Objective", "Setup", "check_status", "compiled_loss", "compiled_members",
           "compiled_value", "mean_traces",
           "grown_case", "growable", "setup"]
