"""The calibration loop: an optax optimiser on the unconstrained coefficients, following the
gradient of an :class:`~jaxmps.calibration.estimators.Estimator`, one compiled iteration."""
from __future__ import annotations

import dataclasses
import functools
import sys
import time as _time
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm.auto import tqdm

from jaxmps.calibration.bounds import Bounds, constrain, make_bounds, unconstrain
from jaxmps.calibration.errors import CalibrationError, GradientOverflow, RolloutFailed
from jaxmps.calibration.estimators import Estimator, Exact, default_estimator
from jaxmps.calibration.loss import as_losses
from jaxmps.calibration.objective import (
    MAX_GROWTH,
    compiled_loss,
    compiled_value,
    growable,
    grown_case,
    mean_traces,
    setup,
)
from jaxmps.core.params import Params
from jaxmps.core.validation import ConfigError, check_compiled

#: the optimiser of the estimators other than :class:`Exact` (unconstrained variables)
DEFAULT_ADAM = optax.adam(0.05)

#: |dL/dz| / L above which an exact gradient is reported as exploded (chaotic sensitivity).
EXPLODED = 1e8


@dataclasses.dataclass
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes:
      fit: names of the fitted coefficients.
      initial, fitted, best: coefficient values (dicts) at the start, at the last evaluated
        iterate and at the iterate with the lowest loss.
      loss_initial, loss_best: ensemble-mean losses at the start and at ``best``.
      history: one dict per iteration: ``loss`` (mean over realisations), ``losses`` (each
        realisation's), ``grad_norm`` (w.r.t. the unconstrained variables) and the coefficient
        values at which the loss was evaluated.
      times: (T,) s at the nominal step; trace_initial, trace_best: probe -> (T,) mean over the
        realisations (each interpolated onto ``times``).
      members: each realisation's ``times`` (R, T) and traces ``initial`` / ``best``: probe ->
        (R, T).
      reference: probe -> the reference on ``times`` (NaN outside the fit window).
      probes: the fitted probes.
      params: the full ``Params`` at ``best`` (ready for ``simulate``).
      wall_s: seconds spent; compile_s: the first evaluation (compilation included).
      settings: case, model, estimator and loss settings (the report's JSON).
      slices: name -> {"values", "loss"}: the mean loss along each coefficient through ``best``
        (see :func:`loss_slices`), filled by the caller.
    """

    fit: tuple[str, ...]
    initial: dict[str, float]
    fitted: dict[str, float]
    best: dict[str, float]
    loss_initial: float
    loss_best: float
    history: list[dict]
    times: np.ndarray
    trace_initial: dict
    trace_best: dict
    members: dict
    reference: dict
    params: Params
    probes: tuple[str, ...]
    wall_s: float
    compile_s: float
    settings: dict = dataclasses.field(default_factory=dict)
    slices: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        mem = {"times": self.members["times"].tolist(),
               **{w: {p: v.tolist() for p, v in self.members[w].items()} for w in ("initial", "best")}}
        return {"fit": list(self.fit), "initial": self.initial, "best": self.best,
                "last": self.fitted, "loss_initial": self.loss_initial,
                "loss_best": self.loss_best, "iterations": len(self.history),
                "history": self.history, "probes": list(self.probes), "wall_s": self.wall_s,
                "compile_s": self.compile_s, "settings": self.settings, "slices": self.slices,
                "realisation_traces": mem}


@functools.lru_cache(maxsize=16)
def _iteration(key, bounds, optimizer, estimator):
    """One compiled optimiser iteration for the objective ``key`` (see
    :func:`~jaxmps.calibration.objective.compiled_loss`); ``optimizer`` an optax transformation,
    or None for L-BFGS. The line search's evaluations use the same cut rollout, so their
    gradients are the estimator's too."""
    fit = key[4]
    bnd = dict(bounds)
    f = compiled_loss(key)
    opt = optax.with_extra_args_support(optimizer or optax.lbfgs())

    def fz(z, states, bases, data):
        return f(constrain(z, fit, bnd, bases), states, bases, data)

    fz_jit = jax.jit(fz)
    f_alone = compiled_value(key)  # outside the estimator's own batch (line searches)
    value_fn = jax.jit(lambda z, states, bases, data: f_alone(constrain(z, fit, bnd, bases),
                                                               states, bases, data)[0])

    def step(z, opt_state, states, bases, data):
        (val, (vals, traces)), g = estimator.value_and_grad(fz_jit)(z, states, bases, data)
        updates, opt_state = opt.update(
            g, opt_state, z, value=val, grad=g,
            value_fn=lambda zz: value_fn(zz, states, bases, data))
        return optax.apply_updates(z, updates), opt_state, val, vals, g, traces

    return opt, jax.jit(step)


def _overflow_message(estimator: Estimator, n_steps: int, dt: float, fit) -> str:
    horizon = f"{n_steps} steps ({n_steps * dt:.3g} s)"
    if estimator.window_for(n_steps) is None:
        return (f"the exact gradient of the loss over {horizon} is not finite: the rollout's "
                f"sensitivity to {', '.join(fit)} grows exponentially through the chaotic part of "
                f"the flow and overflowed. Use the difference estimator (estimator=Differences(); "
                f"jaxmps calibrate --estimator differences), which needs no reverse pass")
    return (f"the windowed gradient (windows of {estimator.window} steps) over {horizon} is not "
            f"finite: shorten the windows (--window-steps {max(1, estimator.window // 4)}), use "
            f"--estimator differences, or check the rollout for NaN")


def calibrate(case, loss, fit: Sequence[str], n_steps: int, *,
              estimator: Estimator | None = None,
              start: dict[str, float] | None = None,
              bounds: dict[str, tuple[float, float]] | None = None,
              optimizer=None, iterations: int = 40, chunk: int = 16, tol: float = 0.0,
              progress: bool = True, stream=None) -> CalibrationResult:
    """Fit the coefficients ``fit`` of ``case`` so that its probes match the references.
    Long by design: the optimisation loop keeps its failure handling, history, best iterate
    and report together, in the order they happen.

    Args:
      case: the case (its ``params`` supply every coefficient that is not fitted).
      loss: a :class:`~jaxmps.calibration.loss.TraceLoss`, or a sequence of them (averaged).
      fit: coefficient names, e.g. ``("a0", "a1")``.
      n_steps: rollout length (static); covers the fit window.
      estimator: the gradient estimator (default :func:`default_estimator`: central
        differences of the mean loss over 4 realisations, robust through impacts; ``Exact()``
        for the exact gradient of one realisation, right where the flow is not chaotic over the
        horizon; ``Windowed(W)`` for windowed sensitivities).
      start: start values (default: the case's).
      bounds: name -> (lo, hi) search interval (default :data:`DEFAULT_BOUNDS`).
      optimizer: an optax transformation acting on the unconstrained variables (default:
        ``optax.lbfgs()`` for :class:`Exact`; ``optax.adam(0.05)`` for the others, whose
        gradients are estimates that a line search's curvature test does not trust; L-BFGS's
        zoom line search differentiates by reverse mode, so never pair it with
        :class:`Differences`). Reuse one object to reuse the compilation.
      iterations: optimiser steps; tol: stop when the loss falls below it.
      chunk: steps per checkpointed chunk of the rollout (memory grows with n_steps/chunk).

    Returns:
      :class:`CalibrationResult`. One compilation serves every iteration, and every later
      calibration with the same case structure, fitted names, bounds, length and optimiser.

    Raises:
      CalibrationError: unknown probe; RolloutFailed: the rollout fails at the start (its cause
      named); GradientOverflow: the gradient at the start is not finite (the horizon and the
      estimator that avoids it named).
    """
    from jaxmps.core.state import status_message

    losses = as_losses(loss)
    fit = tuple(dict.fromkeys(fit))
    if not fit:
        raise ConfigError("nothing to fit: name at least one coefficient, e.g. fit=('a0',)")
    if iterations < 1:
        raise ConfigError(f"iterations={iterations}: need at least 1")
    estimator = default_estimator() if estimator is None else estimator
    if not isinstance(estimator, Estimator):
        raise ConfigError(f"estimator={estimator!r}: give a Differences(), Windowed(...) or Exact() "
                          f"object")
    if optimizer is None and not isinstance(estimator, Exact):
        optimizer = DEFAULT_ADAM
    bnd = make_bounds(fit, bounds)
    check_compiled(case.cfg, case.params, fit)
    names = [p.name for p in case.probes]
    for ls in losses:
        if ls.probe not in names:
            raise CalibrationError(f"case {case.name!r} has no probe {ls.probe!r}; probes: "
                                   f"{', '.join(names)}")
    targets = tuple(ls.probe for ls in losses)
    base = case.params.replace(**(start or {}))

    def build(case):  # the host parts and the compiled iteration of ``case``'s structure
        parts = setup(case, losses, fit, n_steps, estimator, base=base, chunk=chunk)
        return (parts, *_iteration(parts.key, tuple(sorted(bnd.items())), optimizer, estimator))

    parts, opt, step_fn = build(case)
    z = unconstrain(fit, bnd, base)
    step = lambda z, o: step_fn(z, o, parts.states, parts.bases, parts.data)  # noqa: E731
    # strip weak types from the initial optimiser state (optax's line-search info starts
    # weakly typed), else the second iteration would compile the step a second time
    opt_state = jax.tree_util.tree_map(
        lambda a: jax.lax.convert_element_type(a, jnp.asarray(a).dtype), opt.init(z))
    stream = stream or sys.stderr
    bar = tqdm(total=iterations, unit="it", disable=not progress, file=stream, mininterval=0.25,
               desc="calibrate", dynamic_ncols=True)
    values = lambda zz: {k: float(bnd[k].forward(zz[k])) for k in fit}  # noqa: E731
    pick = lambda tr: {p: np.asarray(tr[p]) for p in targets}  # noqa: E731

    history, best, trace0, trace_best = [], None, None, None
    t0 = _time.perf_counter()
    compile_s = 0.0
    it, growth = 0, 0
    while it < iterations:
        z_next, opt_state_next, val, vals, g, traces = step(z, opt_state)
        if it == 0:
            compile_s = _time.perf_counter() - t0
        final = np.asarray(traces["status"])[:, -1]  # each realisation's status bits
        if growable(final) and growth < MAX_GROWTH:
            # capacities are static inside the compiled rollout: grow them, compile, redo
            case, growth = grown_case(case, final), growth + 1
            parts, opt, step_fn = build(case)
            continue
        status = int(np.bitwise_or.reduce(final))
        val = float(val)
        gnorm = float(np.sqrt(sum(float(jnp.sum(v**2)) for v in g.values())))
        failure = (status_message(status) or "NaN loss") if status or not np.isfinite(val) else None
        if failure is None and not np.isfinite(gnorm):
            failure = _overflow_message(estimator, n_steps, float(base.dt), fit)
        if failure:
            if it == 0:
                raise (GradientOverflow if np.isfinite(val) and not status else RolloutFailed)(
                    f"at the start values {values(z)}: {failure}")
            stream.write(f"\ncalibrate: iterate {it} at {values(z)} fails ({failure}); "
                         f"stopping with the best iterate so far\n")
            break
        if it == 0 and estimator.window_for(n_steps) is None and gnorm > EXPLODED * max(val, 1e-300):
            stream.write(f"\ncalibrate: the exact gradient over {n_steps} steps is {gnorm:.3g}, "
                         f"{gnorm / max(val, 1e-300):.2g} x the loss: the sensitivity has exploded "
                         f"(a chaotic flow); its direction says little about the mean response. "
                         f"Use estimator=Differences() (--estimator differences)\n")
        history.append({"loss": val, "losses": [float(v) for v in np.asarray(vals)],
                        "grad_norm": gnorm, **values(z)})
        if trace0 is None:
            trace0 = pick(traces)
        if best is None or val < best[0]:
            best = (val, dict(z))
            trace_best = pick(traces)
        bar.set_postfix_str(f"loss={val:.4e} " + " ".join(f"{k}={v:.5g}" for k, v in values(z).items()),
                            refresh=False)
        bar.update(1)
        last = dict(z)
        if val <= tol:
            break
        z, opt_state = z_next, opt_state_next
        it += 1
    bar.close()
    refs = {}
    for ls in losses:
        ref, mask = ls.grid(parts.nominal)
        refs[ls.probe] = np.where(mask, ref, np.nan)
    best_values = values(best[1])
    mean = lambda tr: {p: np.asarray(v) for p, v in  # noqa: E731
                       mean_traces(tr, tuple(tr), parts.times, parts.nominal).items()}
    return CalibrationResult(
        fit=fit, initial={k: history[0][k] for k in fit}, fitted=values(last),
        best=best_values, loss_initial=history[0]["loss"], loss_best=best[0], history=history,
        times=parts.nominal, trace_initial=mean(trace0), trace_best=mean(trace_best),
        members={"times": parts.times, "initial": trace0, "best": trace_best},
        reference=refs, params=base.replace(**best_values), probes=tuple(dict.fromkeys(targets)),
        wall_s=_time.perf_counter() - t0, compile_s=compile_s,
        settings={"case": case.name, "model": case.cfg.model.name, "dx": case.cfg.l0,
                  "dt": float(base.dt), "n_steps": n_steps, **estimator.describe(),
                  "optimizer": ("lbfgs" if optimizer is None else "adam(0.05)" if optimizer is DEFAULT_ADAM
                                else "custom"),
                  "references": [ls.reference.name for ls in losses],
                  "features": [str(ls.feature) for ls in losses],
                  "shift": [ls.shift for ls in losses], "window": [ls.window for ls in losses],
                  "t_min": [ls.t_min for ls in losses], "t_max": [ls.t_max for ls in losses],
                  "bounds": {k: [b.lo, b.hi] for k, b in bnd.items()}})


def loss_slices(case, loss, result: CalibrationResult, n_steps: int, *,
                estimator: Estimator | None = None, rel: Sequence[float] = (-0.2, -0.1, 0.1, 0.2),
                bounds: dict[str, Bounds] | None = None, chunk: int = 16) -> dict:
    """The ensemble-mean loss along each fitted coefficient through ``result.best``, at
    ``best (1 + r)`` for r in ``rel`` (and at ``best``), forward runs only: shows how well the
    optimum is defined. Returns name -> {"values": [...], "loss": [...]} (sorted by value)."""
    from jaxmps.calibration.objective import Objective

    est = estimator or default_estimator()
    obj = Objective(case, loss, result.fit, n_steps, estimator=est, base=result.params,
                    chunk=chunk)
    bounds = bounds or make_bounds(result.fit)
    out = {}
    for k in result.fit:
        b = bounds[k]
        pts = sorted({result.best[k]} | {result.best[k] * (1 + r) for r in rel
                                          if b.lo < result.best[k] * (1 + r) < b.hi})
        losses = []
        for v in pts:  # a point where a realisation fails is reported as NaN, not dropped
            try:
                losses.append(obj.value({**result.best, k: v}))
            except RolloutFailed:
                losses.append(float("nan"))
        out[k] = {"values": pts, "loss": losses}
    return out


__all__ = ["CalibrationResult", "DEFAULT_ADAM", "EXPLODED", "calibrate", "loss_slices"]
