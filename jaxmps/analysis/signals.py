"""Post-processing measures for comparing pressure models and experiments (host-side NumPy).

- :func:`roughness`: the pressure-oscillation measure of the comparison study: standard deviation
  of a trace about its centred moving average (0.05 s by default) inside a time window, Pa.
- :func:`trace_features`: arrival time, first peak, plateau level and plateau noise of a wall
  pressure trace, for comparisons with experiments (:mod:`jaxmps.data`: judge impact peaks
  loosely, repeated experiments scatter by tens of percent).
- :func:`covered` / :func:`misflagged_surface`: a geometric interior test independent of any
  pressure model's surface rule, to count interior fluid particles wrongly flagged as surface.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.core.state import Kind, Surface


def window_mean(x, width: int, hold_edges: bool = False):
    """Centred moving average of the (T,) signal ``x`` over ``width`` samples: the one moving
    average of the package (the traces' smoothing, the calibration losses, the gauge readings).

    Near the ends the window either shrinks (default: the mean of a constant is that constant,
    and no sample outside the record is invented) or, with ``hold_edges``, the record is extended
    by its end values. Works on NumPy and on traced JAX arrays (differentiable); ``width <= 1``
    returns ``x``.
    """
    xp = jnp if isinstance(x, jax.Array) else np
    width = min(int(width), x.shape[0])  # "same" convolution keeps len(x) only for width <= len(x)
    if width <= 1:
        return x
    if hold_edges:
        pad = xp.pad(x, (width // 2, width - 1 - width // 2), mode="edge")
        return xp.convolve(pad, xp.ones(width, x.dtype) / width, mode="valid")
    if xp is np:
        k = np.ones(width, x.dtype)
        return np.convolve(x, k, mode="same") / np.convolve(np.ones_like(x), k, mode="same")
    # traced: differences of a cumulative sum over the same windows as the "same" convolution
    # (samples i - width//2 .. i + (width-1)//2, cut at the ends). XLA's CPU convolution of a
    # batched (vmapped) trace crashes the process (jaxlib 0.10), and this is O(T) besides.
    n = x.shape[0]
    i = np.arange(n)
    lo, hi = np.maximum(i - width // 2, 0), np.minimum(i + (width - 1) // 2 + 1, n)
    c = jnp.concatenate([jnp.zeros((1,), x.dtype), jnp.cumsum(x)])
    return (c[hi] - c[lo]) / jnp.asarray(hi - lo, x.dtype)


def samples(t: np.ndarray, window: float) -> int:
    """The number of samples of the uniform time grid ``t`` (s) in ``window`` seconds (>= 1)."""
    return max(1, int(round(window / (t[1] - t[0])))) if len(t) >= 2 else 1


def moving_average(t: np.ndarray, v: np.ndarray, window: float) -> np.ndarray:
    """:func:`window_mean` of ``v`` over ``window`` seconds on a uniform grid ``t`` (s), with
    shrinking ends."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    if len(t) < 2 or window <= 0:
        return v.copy()
    return window_mean(v, samples(t, window))


def roughness(t: np.ndarray, v: np.ndarray, t0: float, t1: float, window: float = 0.05) -> float:
    """Standard deviation of ``v - moving_average(v, window)`` over ``t0 <= t <= t1`` (units of v)."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    m = (t >= t0) & (t <= t1)
    if m.sum() < 2:
        raise ValueError(f"roughness window [{t0:g}, {t1:g}] s holds fewer than 2 samples")
    return float(np.std((v - moving_average(t, v, window))[m]))


def trace_features(t: np.ndarray, v: np.ndarray, *, threshold: float, peak_window: float,
                   plateau: tuple[float, float], noise_window: float) -> dict[str, float]:
    """Features of an impact pressure trace (same units in and out).

    Args:
      t, v: (T,) times (s or t*) and values (Pa or p*), any sampling (sorted by time).
      threshold: the arrival is the first crossing of this value (linear interpolation).
      peak_window: the first peak is the maximum within ``[arrival, arrival + peak_window]``.
      plateau: (start, end) of the quasi-static plateau; its level is the mean there.
      noise_window: moving-average width for the plateau noise (std about the average; on an
        irregular grid the trace is first resampled to 1/20 of the window).

    Returns:
      dict: arrival, peak, peak_time, plateau, noise (nan where undefined).
    """
    t, v = np.asarray(t, float), np.asarray(v, float)
    above = np.nonzero(v >= threshold)[0]
    out = dict(arrival=np.nan, peak=np.nan, peak_time=np.nan, plateau=np.nan, noise=np.nan)
    if len(above):
        i = above[0]
        out["arrival"] = float(t[i] if i == 0 else t[i - 1] + (threshold - v[i - 1])
                               / (v[i] - v[i - 1]) * (t[i] - t[i - 1]))
        m = (t >= out["arrival"]) & (t <= out["arrival"] + peak_window)
        if m.any():
            j = np.argmax(np.where(m, v, -np.inf))
            out["peak"], out["peak_time"] = float(v[j]), float(t[j])
    m = (t >= plateau[0]) & (t <= plateau[1])
    if m.sum() >= 2:
        out["plateau"] = float(np.mean(v[m]))
        tg = np.arange(plateau[0], plateau[1], noise_window / 20)
        vg = np.interp(tg, t, v)
        out["noise"] = float(np.std(vg - moving_average(tg, vg, noise_window)))
    return out


def covered(position: np.ndarray, active: np.ndarray, l0: float, radius: float = 2.1,
            sectors: int = 8, chunk: int = 1024) -> np.ndarray:
    """(N,) bool: every one of ``sectors`` equal angular sectors around the particle holds at
    least one other active particle (any kind) within ``radius`` l0.

    A particle of a full lattice is covered (neighbours every 45 degrees within 2.1 l0); one at
    a free surface, a splash droplet or the tip of a jet is not. This is a geometric test, the
    same for every pressure model, used to audit their surface flags."""
    x = np.asarray(position, float)
    act = np.asarray(active, bool)
    n = len(x)
    out = np.zeros(n, bool)
    xa = x[act]
    r2 = (radius * l0) ** 2
    for s in range(0, n, chunk):
        sl = slice(s, min(n, s + chunk))
        d = xa[None, :, :] - x[sl, None, :]
        dist2 = np.sum(d * d, axis=-1)
        near = (dist2 < r2) & (dist2 > 1e-12 * l0 * l0)
        ang = np.arctan2(d[..., 1], d[..., 0])
        # sectors centred on the lattice directions (0, 45, 90 ... degrees), so that lattice
        # neighbours never sit on a sector boundary
        sec = np.floor((ang + np.pi + np.pi / sectors) / (2 * np.pi) * sectors).astype(int) % sectors
        hit = np.zeros((sl.stop - sl.start, sectors), bool)
        rows, cols = np.nonzero(near)
        hit[rows, sec[rows, cols]] = True
        out[sl] = hit.all(axis=1)
    return out & act


def misflagged_surface(position, kind, active, surface, l0: float) -> int:
    """Number of fluid particles that a model flagged as free surface although they are
    :func:`covered` (interior by the geometric test)."""
    fluid = np.asarray(active, bool) & (np.asarray(kind) == Kind.FLUID)
    flagged = fluid & (np.asarray(surface) == Surface.SURFACE)
    if not flagged.any():
        return 0
    return int(np.sum(flagged & covered(position, active, l0)))


__all__ = ["covered", "misflagged_surface", "moving_average", "roughness", "trace_features"]


def oscillation(t: np.ndarray, y: np.ndarray) -> dict:
    """Mean over whole periods, frequency and half peak-to-peak amplitude of a trace (host side).

    Period from the upward crossings of the mean (linear interpolation between samples)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    m = 0.5 * (y.max() + y.min())
    for _ in range(3):
        d = y - m
        up = np.nonzero((d[:-1] < 0) & (d[1:] >= 0))[0]
        if len(up) < 2:
            return {"mean": float(np.mean(y)), "frequency": float("nan"),
                    "amplitude": float(0.5 * (y.max() - y.min())), "periods": 0}
        tc = t[up] - d[up] * (t[up + 1] - t[up]) / (d[up + 1] - d[up])
        i0, i1 = up[0], up[-1]
        m = float(np.mean(y[i0:i1 + 1]))
    per = (tc[-1] - tc[0]) / (len(tc) - 1)
    seg = y[up[0]:up[-1] + 1]
    return {"mean": m, "frequency": 1.0 / per, "amplitude": float(0.5 * (seg.max() - seg.min())),
            "periods": len(tc) - 1}
