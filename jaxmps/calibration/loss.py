"""Misfits of a probe trace of a rollout against a reference: point-wise on the smoothed traces,
or on one feature of them (arrival time, first peak, impulse, plateau level).

A :class:`TraceLoss` binds to a rollout's time grid in two parts, so that one compilation serves
every reference and every realisation: :meth:`TraceLoss.static` (hashable, from the nominal step)
and :meth:`TraceLoss.data` (arrays, one set per realisation's grid, which may be stacked and
``vmap``-ped). :func:`value` evaluates a term from the model trace and the two parts.

Features are smooth functions of the trace, so their gradients exist:

- ``PEAK``: a soft maximum over the fit window, ``tau log mean exp(p / tau)`` with ``tau`` 1 % of
  the loss scale (within ``tau log T`` of the true maximum, the same bias on model and reference);
- ``ARRIVAL``: the first crossing of ``threshold``, ``t_min + dt sum_k prod_{j<=k}
  (1 - sigmoid((p_j - threshold) / delta))``, ``delta`` 5 % of the threshold (s);
- ``IMPULSE``: ``sum_k p_k dt`` over the fit window (Pa s);
- ``PLATEAU``: the mean over the fit window (Pa);
- ``ROUGHNESS``: the rms of the *unsmoothed* trace about its ``window`` moving average over the fit
  window (Pa): the pressure oscillation of the study, which the source coefficients act on and which
  a smoothed trace averages away.
"""
from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.analysis.signals import window_mean
from jaxmps.calibration.errors import CalibrationError
from jaxmps.calibration.reference import Trace, onset_time


class Feature(enum.StrEnum):
    """What of a trace a :class:`TraceLoss` compares."""

    TRACE = "trace"          #: point-wise, the mean squared difference over the fit window
    ARRIVAL = "arrival"      #: first crossing of the threshold, s
    PEAK = "peak"            #: soft maximum over the fit window, Pa
    IMPULSE = "impulse"      #: time integral over the fit window, Pa s
    PLATEAU = "plateau"      #: mean over the fit window, Pa
    ROUGHNESS = "roughness"  #: rms of the trace about its moving average over the fit window, Pa


@dataclasses.dataclass(frozen=True)
class TraceLoss:
    """A squared misfit of a probe trace against a reference on the model's time grid.

    The reference is interpolated (on the host, once per grid) onto the rollout's step times
    t_k = t0 + k dt; both signals are smoothed by the same centred moving average of ``window``
    seconds; the samples inside ``[t_min, t_max]`` that the reference covers count. For
    ``Feature.TRACE`` the loss is their mean squared difference / scale^2; for a feature, the
    squared difference of the feature of model and reference, over scale^2 (pressures),
    (scale (t_max - t_min))^2 (impulse) or (t_max - t_min)^2 (arrival).

    Attributes:
      probe: probe name of the case (e.g. ``"wall_pressure_1"``).
      reference: the reference trace.
      shift: s, added to the reference's times (experiments start the clock differently).
      window: s, moving-average width (0 = none; the study averages over 0.1 s).
      t_min, t_max: s, fit window (None = the whole overlap).
      scale: the value that makes the loss non-dimensional (e.g. rho g H); None = max |reference|.
      feature: what is compared (:class:`Feature`).
      threshold: the arrival threshold in the probe's units (``Feature.ARRIVAL``; default 20 % of
        the loss scale).
    """

    probe: str
    reference: Trace
    shift: float = 0.0
    window: float = 0.0
    t_min: float | None = None
    t_max: float | None = None
    scale: float | None = None
    feature: Feature = Feature.TRACE
    threshold: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "feature", Feature(self.feature))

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

    def static(self, dt: float) -> tuple:
        """The hashable part: (feature, moving-average width in samples) for the step ``dt``."""
        return self.feature, max(1, int(round(self.window / dt)))

    def data(self, times: np.ndarray, static: tuple) -> dict[str, jax.Array]:
        """The arrays of :func:`value` for rollouts sampled at ``times`` (s)."""
        times = np.asarray(times, float)
        feature, width = static
        ref, mask = self.grid(times)
        scale = self.scale or float(np.max(np.abs(self.reference.value))) or 1.0
        span = float(times[mask][-1] - times[mask][0])
        threshold = self.threshold if self.threshold is not None else 0.2 * scale
        d = {"ref": window_mean(jnp.asarray(ref), width), "mask": jnp.asarray(mask, float),
             "scale": jnp.asarray(scale), "dt": jnp.asarray(times[1] - times[0] if len(times) > 1 else 1.0),
             "t0": jnp.asarray(times[mask][0]), "span": jnp.asarray(max(span, 1e-12)),
             "threshold": jnp.asarray(threshold)}
        if feature is Feature.ROUGHNESS:
            d["ref_feature"] = roughness_of(jnp.asarray(ref), width, d)
        elif feature is not Feature.TRACE:
            d["ref_feature"] = feature_of(d["ref"], feature, d)
        return d

    def arrays(self, times: np.ndarray, dt: float) -> tuple[tuple, dict[str, jax.Array]]:
        """(static, data) for rollouts sampled at ``times`` with step ``dt``."""
        st = self.static(dt)
        return st, self.data(times, st)

    def bind(self, times: np.ndarray, dt: float) -> Callable[[dict], jax.Array]:
        """``loss(traces) -> scalar`` for rollouts sampled at ``times`` (s) with step ``dt``."""
        st, d = self.arrays(times, dt)
        return lambda traces: value(traces[self.probe], st, d)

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


def feature_of(smooth: jax.Array, feature: Feature, d: dict) -> jax.Array:
    """The ``feature`` (0-d) of a smoothed (T,) trace over the fit window of ``d``."""
    m, mask = smooth, d["mask"]
    if feature is Feature.PLATEAU:
        return jnp.sum(mask * m) / jnp.sum(mask)
    if feature is Feature.IMPULSE:
        return jnp.sum(mask * m) * d["dt"]
    if feature is Feature.PEAK:
        tau = 0.01 * d["scale"]
        big = jnp.where(mask > 0, m / tau, -jnp.inf)
        return tau * (jax.nn.logsumexp(big) - jnp.log(jnp.sum(mask)))
    if feature is Feature.ARRIVAL:
        delta = 0.05 * jnp.abs(d["threshold"]) + 1e-12
        not_yet = jnp.cumsum(mask * jax.nn.log_sigmoid(-(m - d["threshold"]) / delta))
        return d["t0"] + d["dt"] * jnp.sum(mask * jnp.exp(not_yet))
    raise ValueError(f"no feature {feature!r}")


def roughness_of(raw: jax.Array, width: int, d: dict) -> jax.Array:
    """The rms (0-d) of the (T,) unsmoothed trace about its ``width``-sample moving average over
    the fit window of ``d`` (a floor of 1e-12 of the scale keeps the square root differentiable)."""
    dev2 = (raw - window_mean(raw, width)) ** 2
    return jnp.sqrt(jnp.sum(d["mask"] * dev2) / jnp.sum(d["mask"]) + (1e-12 * d["scale"]) ** 2)


def value(model: jax.Array, static: tuple, d: dict) -> jax.Array:
    """The loss (0-d) of the (T,) model trace for the parts of :meth:`TraceLoss.arrays`."""
    feature, width = static
    if feature is Feature.ROUGHNESS:
        return ((roughness_of(model, width, d) - d["ref_feature"]) / d["scale"]) ** 2
    m = window_mean(model, width)
    if feature is Feature.TRACE:
        w = d["mask"] / jnp.sum(d["mask"])
        return jnp.sum(w * (m - d["ref"]) ** 2) / d["scale"] ** 2
    unit = {Feature.ARRIVAL: d["span"], Feature.IMPULSE: d["scale"] * d["span"]}.get(feature, d["scale"])
    return ((feature_of(m, feature, d) - d["ref_feature"]) / unit) ** 2


def misfit(model: jax.Array, width: int, data: dict[str, jax.Array]) -> jax.Array:
    """Point-wise loss of the (T,) ``model`` trace: :func:`value` with ``Feature.TRACE``."""
    return value(model, (Feature.TRACE, width), data)


def as_losses(loss) -> tuple[TraceLoss, ...]:
    """``loss`` (one :class:`TraceLoss` or several) as a non-empty tuple."""
    losses = (loss,) if isinstance(loss, TraceLoss) else tuple(loss)
    if not losses:
        raise CalibrationError("no reference trace to fit")
    return losses


def total(traces: dict, probes: Sequence[str], statics: Sequence[tuple],
          data: Sequence[dict]) -> jax.Array:
    """Mean of the losses of every term (0-d): term i compares ``traces[probes[i]]``."""
    return sum(value(traces[p], st, d) for p, st, d in zip(probes, statics, data)) / len(probes)
