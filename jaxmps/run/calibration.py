"""Gradient calibration of model coefficients against reference pressure traces.

The pieces compose like optax transformations:

- :class:`Trace` / :func:`load_reference`: a reference signal (time in s, value in the probe's
  units) from a CSV, by path or by the name of a bundled dataset (:mod:`jaxmps.data`;
  non-dimensional ``t_star, p_star`` columns, made dimensional with the column height H) or from a
  probe of another run file.
- :class:`Bounds`: a bijection between unconstrained reals and an open interval, so that an
  optimiser never steps a coefficient out of its valid range (``lo + (hi - lo) sigmoid(z)``).
- :class:`TraceLoss`: the misfit between a probe of a rollout and the reference on the rollout's
  uniform time grid: optional time shift or onset alignment, a moving-average window (the
  study's 0.1 s averaging, or shorter), a fit window, optional non-dimensional axes.
- :func:`calibrate`: an optax loop over ``jax.value_and_grad`` of the loss of a whole
  checkpointed :func:`~jaxmps.driver.rollout`, compiled once.

Gradients flow through the continuous parts of every step (sources, PPE coefficients,
pressure gradient, viscous and gravity terms); neighbour indices, surface flags and collision
triggers are discrete and carry none (``jax.lax.stop_gradient`` in the models). The PPE is
differentiated implicitly (adjoint solve with the same CG tolerance ``cg_tol``; 1e-8 by default in
float64, which gives gradients to ~1e-7 relative on short rollouts, see ``tests/test_gradients.py``).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import sys
import time as _time
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from jaxmps import data as bundled
from jaxmps.analysis.signals import window_mean
from jaxmps.core.params import PARAM_SPECS, Params
from jaxmps.core.validation import ConfigError, check_compiled

#: Coefficients a calibration may fit, with default search intervals (narrower than the
#: validity ranges of ``PARAM_SPECS`` where the physics demands: c stays a small perturbation).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "a0": (0.0, 1.0), "a1": (0.0, 2.0), "a2": (0.0, 2.0), "gamma": (0.0, 0.2),
    "c": (1.0, 1.05), "relax": (0.0, 1.5), "nu": (0.0, 1e-4), "p_art": (0.0, 1000.0),
    "alpha": (0.0, 1e-7), "restitution": (0.0, 1.0),
}


class CalibrationError(ValueError):
    """A calibration that cannot start: bad reference, no overlap with the fit window."""


class RolloutFailed(CalibrationError):
    """The rollout at the start values fails numerically (its status bits are named)."""


# ------------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Trace:
    """A signal against time.

    Attributes:
      time: (T,) s, increasing.
      value: (T,) in ``units``.
      name: what it is (file and column, or run file and probe).
      units: e.g. ``"Pa"``.
    """

    time: np.ndarray
    value: np.ndarray
    name: str = ""
    units: str = "Pa"


def _read_csv(path: str) -> tuple[list[str], np.ndarray]:
    try:
        with open(path) as f:
            lines = [ln.strip() for ln in f if ln.strip() and not ln.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationError(f"cannot read the reference {path!r}: {e}") from None
    if len(lines) < 3:
        raise CalibrationError(f"{path!r}: fewer than two data rows after the header")
    header = [h.strip() for h in lines[0].split(",")]
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    except ValueError as e:
        raise CalibrationError(f"{path!r}: not a numeric CSV after the header ({e})") from None
    return header, data


def load_reference(source: str, *, H: float | None = None, rho: float = 1000.0,
                   g: float = 9.81) -> Trace:
    """Read a reference trace.

    Args:
      source: ``file.csv`` with columns ``t_star, p_star`` (t* = t sqrt(g/H), p* = p/(rho g H);
        the bundled datasets of :mod:`jaxmps.data`, which may be named instead of a path, e.g.
        ``lobovsky_2014_h300_p1``) or ``t, p`` in s and Pa; or ``run.h5:probe`` for a probe of a
        jaxmps run file.
      H: column height, m; required for non-dimensional CSVs.
      rho, g: density (kg/m^3) and gravity (m/s^2) of the non-dimensionalisation.

    Returns:
      the trace in s and Pa, sorted by time (digitised curves are slightly out of order) with
      duplicate times averaged.

    Raises:
      CalibrationError: missing file, unknown columns, or H missing for a t*/p* file.
    """
    path, _, probe = source.partition(":") if not os.path.exists(source) else (source, "", "")
    if not os.path.exists(path) and not probe:
        try:
            path = bundled.path(path)
        except KeyError:
            pass
    if not os.path.exists(path):
        raise CalibrationError(f"reference {path!r} does not exist")
    if path.endswith((".h5", ".hdf5")):
        from jaxmps.run.io import RunFileError, load

        try:
            run = load(path)
        except RunFileError as e:
            raise CalibrationError(str(e)) from None
        if probe not in run.probes:
            raise CalibrationError(f"{path!r} has no probe {probe!r}; probes: "
                                   f"{', '.join(run.probes)} (write FILE.h5:PROBE)")
        t, v = run.probes[probe]
        return Trace(np.asarray(t, float), np.asarray(v, float), f"{path}:{probe}",
                     run.probe_info.get(probe, {}).get("units", "Pa"))
    if probe:
        raise CalibrationError(f"{source!r}: FILE:PROBE is for run files (.h5); a CSV holds one trace")
    header, data = _read_csv(path)
    cols = [h.lower() for h in header]
    if cols[:2] == ["t_star", "p_star"]:
        if H is None:
            raise CalibrationError(f"{path!r} is non-dimensional (t_star, p_star): give the "
                                   f"column height H (m), e.g. --H 0.3 for Lobovsky H = 300 mm")
        t, v = data[:, 0] / math.sqrt(g / H), data[:, 1] * rho * g * H
    elif cols[:2] in (["t", "p"], ["time", "pressure"], ["t_s", "p_pa"]):
        t, v = data[:, 0], data[:, 1]
    else:
        raise CalibrationError(f"{path!r}: columns {header[:2]} not understood; expected "
                               f"'t_star,p_star' or 't,p' (s, Pa)")
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    tu, inv = np.unique(t, return_inverse=True)
    vu = np.bincount(inv, weights=v) / np.bincount(inv)
    return Trace(tu, vu, os.path.basename(path))


# ------------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Bounds:
    """Open interval (lo, hi) as the image of R: v = lo + (hi - lo) sigmoid(z)."""

    lo: float
    hi: float

    def __post_init__(self):
        if not self.hi > self.lo:
            raise ConfigError(f"bounds ({self.lo:g}, {self.hi:g}): need lo < hi")

    def forward(self, z):
        return self.lo + (self.hi - self.lo) * jax.nn.sigmoid(z)

    def inverse(self, v):
        f = (np.asarray(v, float) - self.lo) / (self.hi - self.lo)
        if not 0.0 < f < 1.0:
            raise ConfigError(f"start value {float(v):g} is not inside the bounds "
                              f"({self.lo:g}, {self.hi:g})")
        return float(np.log(f) - np.log1p(-f))


def make_bounds(fit: Sequence[str], bounds: dict[str, tuple[float, float]] | None = None
                ) -> dict[str, Bounds]:
    """Bounds for each fitted name: ``bounds`` first, then ``DEFAULT_BOUNDS``, then the validity
    range of ``PARAM_SPECS``. Raises ConfigError for names that are not coefficients."""
    out = {}
    for name in fit:
        if name not in PARAM_SPECS or name == "dt":
            from jaxmps.core.validation import suggest

            raise ConfigError(f"cannot fit {name!r}{suggest(name, PARAM_SPECS)}: fit one of "
                              f"{', '.join(k for k in PARAM_SPECS if k != 'dt')}")
        lo, hi = (bounds or {}).get(name) or DEFAULT_BOUNDS.get(name) or (PARAM_SPECS[name].lo, PARAM_SPECS[name].hi)
        out[name] = Bounds(float(lo), float(hi))
    return out


# ------------------------------------------------------------------------------------------------
def onset_time(t: np.ndarray, v: np.ndarray, threshold: float) -> float:
    """First time the signal reaches ``threshold`` (linear interpolation), s; nan if never."""
    above = np.nonzero(v >= threshold)[0]
    if len(above) == 0:
        return float("nan")
    i = above[0]
    if i == 0:
        return float(t[0])
    f = (threshold - v[i - 1]) / (v[i] - v[i - 1])
    return float(t[i - 1] + f * (t[i] - t[i - 1]))


@dataclasses.dataclass(frozen=True)
class TraceLoss:
    """Mean squared misfit of a probe trace against a reference on the model's time grid.

    The reference is interpolated (on the host, once) onto the rollout's step times
    t_k = t0 + k dt; both signals are smoothed by the same centred moving average of ``window``
    seconds; the misfit is averaged over the samples inside ``[t_min, t_max]`` that the reference
    covers, and divided by ``scale**2``.

    Attributes:
      probe: probe name of the case (e.g. ``"wall_pressure_1"``).
      reference: the reference trace.
      shift: s, added to the reference's times (experiments start the clock differently).
      window: s, moving-average width (0 = none; the study averages over 0.1 s).
      t_min, t_max: s, fit window (None = the whole overlap).
      scale: the value that makes the loss non-dimensional (e.g. rho g H); None = max |reference|.
    """

    probe: str
    reference: Trace
    shift: float = 0.0
    window: float = 0.0
    t_min: float | None = None
    t_max: float | None = None
    scale: float | None = None

    def grid(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(reference values on ``times``, mask of samples that count), host arrays."""
        tr = self.reference.time + self.shift
        ref = np.interp(times, tr, self.reference.value)
        mask = (times >= tr[0]) & (times <= tr[-1])
        if self.t_min is not None:
            mask &= times >= self.t_min
        if self.t_max is not None:
            mask &= times <= self.t_max
        if mask.sum() < 2:
            raise CalibrationError(
                f"the reference {self.reference.name!r} (t = {tr[0]:.3g}..{tr[-1]:.3g} s after "
                f"shift {self.shift:g} s) and the fit window overlap the rollout "
                f"(t = {times[0]:.3g}..{times[-1]:.3g} s) in fewer than 2 samples: run longer "
                f"(n_steps), or change shift / t_min / t_max")
        return ref, mask

    def arrays(self, times: np.ndarray, dt: float) -> tuple[int, dict[str, jax.Array]]:
        """(moving-average width in samples, traced data of :func:`misfit`) for rollouts
        sampled at ``times`` (s) with step ``dt``."""
        ref, mask = self.grid(np.asarray(times, float))
        width = max(1, int(round(self.window / dt)))
        scale = self.scale or float(np.max(np.abs(self.reference.value))) or 1.0
        ref_s = window_mean(jnp.asarray(ref), width)
        return width, {"ref": ref_s, "weight": jnp.asarray(mask / mask.sum()),
                       "scale": jnp.asarray(scale)}

    def bind(self, times: np.ndarray, dt: float) -> Callable[[dict], jax.Array]:
        """``loss(traces) -> scalar`` for rollouts sampled at ``times`` (s) with step ``dt``."""
        width, data = self.arrays(times, dt)
        return lambda traces: misfit(traces[self.probe], width, data)

    def aligned(self, model_trace: Trace, threshold: float) -> TraceLoss:
        """A copy whose ``shift`` makes the reference's onset (first crossing of ``threshold``)
        coincide with the model's; the shift is then fixed during the fit."""
        t_ref = onset_time(self.reference.time, self.reference.value, threshold)
        t_mod = onset_time(model_trace.time, model_trace.value, threshold)
        if not (np.isfinite(t_ref) and np.isfinite(t_mod)):
            raise CalibrationError(f"onset alignment: the {'reference' if not np.isfinite(t_ref) else 'model'}"
                                   f" trace never reaches {threshold:g}; lower the threshold or "
                                   f"give a shift")
        return dataclasses.replace(self, shift=t_mod - t_ref)


def misfit(model: jax.Array, width: int, data: dict[str, jax.Array]) -> jax.Array:
    """Weighted mean squared difference of the smoothed (T,) ``model`` trace and the smoothed
    reference ``data["ref"]``, over ``data["weight"]`` (sums to 1), divided by scale^2."""
    m = window_mean(model, width)
    return jnp.sum(data["weight"] * (m - data["ref"]) ** 2) / data["scale"] ** 2


# ------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes:
      fit: names of the fitted coefficients.
      initial, fitted, best: coefficient values (dicts) at the start, at the last evaluated
        iterate and at the iterate with the lowest loss.
      loss_initial, loss_best: losses at the start and at ``best``.
      history: one dict per iteration: ``loss``, ``grad_norm`` (w.r.t. the unconstrained
        variables) and the coefficient values at which the loss was evaluated.
      times: (T,) s of the model traces; trace_initial, trace_best: probe -> (T,) values.
      reference: probe -> the reference on ``times`` (NaN outside the fit window).
      probes: the fitted probes.
      params: the full ``Params`` at ``best`` (ready for ``simulate``).
      wall_s: seconds spent; compile_s: the first evaluation (compilation included).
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
    reference: dict
    params: Params
    probes: tuple[str, ...]
    wall_s: float
    compile_s: float
    settings: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        return {"fit": list(self.fit), "initial": self.initial, "best": self.best,
                "last": self.fitted, "loss_initial": self.loss_initial,
                "loss_best": self.loss_best, "iterations": len(self.history),
                "history": self.history, "probes": list(self.probes), "wall_s": self.wall_s,
                "compile_s": self.compile_s, "settings": self.settings}


def _unconstrain(fit, bounds, base):
    return {k: jnp.asarray(bounds[k].inverse(getattr(base, k)), base.dt.dtype) for k in fit}


def _constrain(z, fit, bounds, base):
    return {k: bounds[k].forward(z[k]).astype(getattr(base, k).dtype) for k in fit}


def _as_losses(loss) -> tuple[TraceLoss, ...]:
    losses = (loss,) if isinstance(loss, TraceLoss) else tuple(loss)
    if not losses:
        raise CalibrationError("no reference trace to fit")
    return losses


def _total(traces, targets, widths, data):
    """Mean of the misfits of every (probe name, reference) pair."""
    return sum(misfit(traces[p], w, d) for p, w, d in zip(targets, widths, data)) / len(targets)


def objective(case, loss, fit: Sequence[str], bounds: dict[str, Bounds],
              n_steps: int, *, chunk: int = 16, base: Params | None = None):
    """``(f, times)``: ``f(z) -> (loss, traces)`` is the loss of a rollout at unconstrained
    variables ``z`` (dict name -> 0-d array), differentiable; ``loss`` is a :class:`TraceLoss`
    or a sequence of them (averaged); ``base`` supplies the other coefficients; ``times``
    (n_steps,) s are the rollout's sample times."""
    from jaxmps.run.driver import rollout

    losses = _as_losses(loss)
    base = case.params if base is None else base
    times = float(case.state.time) + float(base.dt) * np.arange(1, n_steps + 1)
    widths, data = zip(*(ls.arrays(times, float(base.dt)) for ls in losses))

    def f(z):
        traces = rollout(case, base.replace(**_constrain(z, fit, bounds, base)), n_steps,
                         chunk=chunk)
        return _total(traces, [ls.probe for ls in losses], widths, data), traces

    return f, times


@functools.lru_cache(maxsize=16)
def _iteration(cfg, probes, targets, fit, bounds, n_steps, chunk, widths, optimizer):
    """One compiled optimiser iteration, cached on everything static, so that repeated
    calibrations (other references, start values, coefficients not fitted) reuse it.
    ``targets``: the fitted probe names; ``optimizer``: an optax transformation, or None for
    L-BFGS."""
    import optax

    from jaxmps.run.driver import rollout_static

    bnd = dict(bounds)
    opt = optax.with_extra_args_support(optimizer or optax.lbfgs())

    def f(z, state, base, data):
        traces = rollout_static(cfg, probes, state,
                                base.replace(**_constrain(z, fit, bnd, base)), n_steps,
                                chunk=chunk)
        return _total(traces, targets, widths, data), traces

    # the rollout as a jitted function of all its inputs: its value-and-gradient and the line
    # search's evaluations below then reuse one trace of the rollout instead of tracing it three
    # times (trace of the iteration 9.4-13.2 -> 3.7-4.7 s at the suite's tank)
    f_jit = jax.jit(f)

    def step(z, opt_state, state, base, data):
        # value, gradient and the update; L-BFGS evaluates further rollouts in its line search
        (val, traces), g = jax.value_and_grad(f_jit, has_aux=True)(z, state, base, data)
        updates, opt_state = opt.update(
            g, opt_state, z, value=val, grad=g,
            value_fn=lambda zz: f_jit(zz, state, base, data)[0])
        return optax.apply_updates(z, updates), opt_state, val, g, traces

    return opt, jax.jit(step)


def calibrate(case, loss, fit: Sequence[str], n_steps: int, *,
              start: dict[str, float] | None = None,
              bounds: dict[str, tuple[float, float]] | None = None,
              optimizer=None, iterations: int = 40, chunk: int = 16, tol: float = 0.0,
              progress: bool = True, stream=None) -> CalibrationResult:
    """Fit the coefficients ``fit`` of ``case`` so that its probes match the references.
    Long by design: the optimisation loop keeps its failure handling, history, best iterate
    and report together, in the order they happen.

    Args:
      case: the case (its ``params`` supply every coefficient that is not fitted).
      loss: a :class:`TraceLoss`, or a sequence of them (e.g. several sensors; averaged).
      fit: coefficient names, e.g. ``("a0", "a1")``.
      n_steps: rollout length (static); covers the fit window.
      start: start values (default: the case's).
      bounds: name -> (lo, hi) search interval (default :data:`DEFAULT_BOUNDS`).
      optimizer: an optax transformation acting on the unconstrained variables (default
        ``optax.lbfgs()`` with its zoom line search; ``optax.adam(0.05)`` also works but is slower
        in the narrow valleys these losses have). Reuse one object to reuse the compilation.
      iterations: optimiser steps; tol: stop when the loss falls below it.
      chunk: steps per checkpointed chunk of the rollout (memory grows with n_steps/chunk).

    Returns:
      :class:`CalibrationResult`. One compilation serves every iteration, and every later
      calibration with the same case structure, fitted names, bounds, length and optimiser.

    Raises:
      CalibrationError: unknown probe, or the rollout fails at the start (its cause named).
    """
    from jaxmps.core.state import status_message

    losses = _as_losses(loss)
    fit = tuple(dict.fromkeys(fit))
    if not fit:
        raise ConfigError("nothing to fit: name at least one coefficient, e.g. fit=('a0',)")
    if iterations < 1:
        raise ConfigError(f"iterations={iterations}: need at least 1")
    bnd = make_bounds(fit, bounds)
    check_compiled(case.cfg, case.params, fit)
    names = [p.name for p in case.probes]
    for ls in losses:
        if ls.probe not in names:
            raise CalibrationError(f"case {case.name!r} has no probe {ls.probe!r}; probes: "
                                   f"{', '.join(names)}")
    targets = tuple(ls.probe for ls in losses)
    base = case.params.replace(**(start or {}))
    z = _unconstrain(fit, bnd, base)
    times = float(case.state.time) + float(base.dt) * np.arange(1, n_steps + 1)
    widths, data = zip(*(ls.arrays(times, float(base.dt)) for ls in losses))
    opt, step_fn = _iteration(case.cfg, case.probes, targets, fit,
                              tuple(sorted(bnd.items())), n_steps, chunk, tuple(widths),
                              optimizer)
    step = lambda z, o: step_fn(z, o, case.state, base, tuple(data))  # noqa: E731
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
    for it in range(iterations):
        z_next, opt_state_next, val, g, traces = step(z, opt_state)
        if it == 0:
            compile_s = _time.perf_counter() - t0
        status = int(np.asarray(traces["status"])[-1])
        val = float(val)
        if status or not np.isfinite(val):
            causes = status_message(status) or "NaN loss"
            if it == 0:
                raise RolloutFailed(f"the rollout at the start values fails: {causes}")
            stream.write(f"\ncalibrate: iterate {it} at {values(z)} fails ({causes}); "
                         f"stopping with the best iterate so far\n")
            break
        gnorm = float(np.sqrt(sum(float(jnp.sum(v**2)) for v in g.values())))
        history.append({"loss": val, "grad_norm": gnorm, **values(z)})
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
    bar.close()
    refs = {}
    for ls in losses:
        ref, mask = ls.grid(times)
        refs[ls.probe] = np.where(mask, ref, np.nan)
    best_values = values(best[1])
    return CalibrationResult(
        fit=fit, initial={k: history[0][k] for k in fit}, fitted=values(last),
        best=best_values, loss_initial=history[0]["loss"], loss_best=best[0], history=history,
        times=times, trace_initial=trace0, trace_best=trace_best, reference=refs,
        params=base.replace(**best_values), probes=targets,
        wall_s=_time.perf_counter() - t0, compile_s=compile_s,
        settings={"case": case.name, "model": case.cfg.model.name, "dx": case.cfg.l0,
                  "n_steps": n_steps, "references": [ls.reference.name for ls in losses],
                  "shift": [ls.shift for ls in losses], "window": [ls.window for ls in losses],
                  "t_min": [ls.t_min for ls in losses], "t_max": [ls.t_max for ls in losses],
                  "bounds": {k: [b.lo, b.hi] for k, b in bnd.items()}})


def report(result: CalibrationResult, out: str, *, scale: float | None = None,
           time_scale: float | None = None) -> list[str]:
    """Write ``calibration.json``, ``loss.png`` and ``trace.png`` into the folder ``out``.

    ``scale`` / ``time_scale`` (e.g. rho g H and sqrt(H/g)) draw the trace on p*, t* axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, n) for n in ("calibration.json", "loss.png", "trace.png")]
    with open(paths[0], "w") as f:
        json.dump(result.to_json(), f, indent=1)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.semilogy([h["loss"] for h in result.history], "o-", ms=3)
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss")
    ax.set_title("calibration: " + ", ".join(result.fit))
    fig.tight_layout()
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    ps, ts = scale or 1.0, time_scale or 1.0
    n = len(result.probes)
    fig, axes = plt.subplots(n, 1, figsize=(7, 3.0 * n), squeeze=False)
    for ax, pr in zip(axes[:, 0], result.probes):
        ax.plot(result.times / ts, result.reference[pr] / ps, "k-", lw=2, label="reference")
        ax.plot(result.times / ts, result.trace_initial[pr] / ps, lw=0.8, alpha=0.7,
                label="start " + " ".join(f"{k}={v:.4g}" for k, v in result.initial.items()))
        ax.plot(result.times / ts, result.trace_best[pr] / ps, lw=0.8,
                label="fitted " + " ".join(f"{k}={v:.4g}" for k, v in result.best.items()))
        ax.set_ylabel(("p*" if scale else "p (Pa)") + f"  [{pr}]")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("t*" if time_scale else "t (s)")
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths


__all__ = ["Bounds", "CalibrationError", "RolloutFailed", "CalibrationResult", "DEFAULT_BOUNDS", "Trace",
           "TraceLoss", "calibrate", "load_reference", "make_bounds",
           "misfit", "objective", "onset_time", "report"]
