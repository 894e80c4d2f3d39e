"""Readings of wave-gauge records (host side, numpy): the solitary wave's crest, fitted height,
celerity, tail and noise at a gauge, realisation means, and standing-wave fits.

Every function takes the sampled records of a finished run (time (T,) s, surface elevation
(T,) m) and compares them with the solitary wave the paddle law aims at (Boussinesq or Rayleigh
constants, :func:`jaxmps.motion.paddles.solitary_constants`) or with linear standing-wave theory.
"""
from __future__ import annotations

import math

import numpy as np

from jaxmps.analysis.signals import samples, window_mean
from jaxmps.core.constants import G
from jaxmps.motion.paddles import SOLITARY_LAWS, solitary_constants

#: position of the study's wave gauge WH, m from the paddle's rest position
GAUGE_WH = 2.0


def standing_wave_frequency(k: float, h: float, g: float = G) -> float:
    """Linear gravity-wave angular frequency omega = sqrt(g k tanh(k h)), rad/s (k in 1/m, h in m)."""
    return math.sqrt(g * k * math.tanh(k * h))


def smooth(t: np.ndarray, eta: np.ndarray, window: float) -> np.ndarray:
    """Centred moving average of ``eta`` over ``window`` seconds (uniform sampling assumed), the
    record held at its end values (:func:`jaxmps.analysis.signals.window_mean`)."""
    if len(t) < 2:
        return eta
    return window_mean(np.asarray(eta), samples(t, window), hold_edges=True)


def _peak_time(t: np.ndarray, v: np.ndarray) -> float:
    """Time of the maximum of ``v`` on the uniform grid ``t``, refined by the parabola through
    the three samples around it (s)."""
    j = int(np.argmax(v))
    tp = float(t[j])
    if 0 < j < len(t) - 1:
        a, b, c = v[j - 1], v[j], v[j + 1]
        den = a - 2 * b + c
        if den < 0:
            tp += 0.5 * (a - c) / den * (t[1] - t[0])
    return tp


def _above_half(s: np.ndarray, i: int) -> tuple[int, int]:
    """(lo, hi): the run of samples around the maximum ``s[i]`` that stay above half of it."""
    half = 0.5 * s[i]
    lo, hi = i, i
    while lo > 0 and s[lo - 1] > half:
        lo -= 1
    while hi < len(s) - 1 and s[hi + 1] > half:
        hi += 1
    return lo, hi


def crest(t: np.ndarray, eta: np.ndarray, window: float = 0.05,
          tau: float | None = None) -> dict[str, float]:
    """Crest of a gauge trace.

    Args:
      t: (T,) s, uniform; eta: (T,) m.
      window: moving-average window for the height, s.
      tau: time scale 1/(kc) of the expected sech^2 pulse, s. Given, the crest time is the peak
        of the trace smoothed over tau/2 (parabolic refinement): the particle noise of a gauge
        (up to half a spacing) barely moves it, and a trailing shelf behind the wave does not
        pull it late (as a centroid would); ``time_mf`` is the peak of the matched filter
        sum_t eta(t) sech^2((t - t_c)/tau) (the arrival time used for celerities). Without
        tau: the centroid of the hump above half its height.

    Returns:
      dict with ``height`` (max of the ``window``-second moving average, m: the particle gauge
      jumps by up to a spacing as particles cross the column, and the raw maximum picks the
      noise), ``height_raw`` (max of the raw trace), ``time`` (s) and ``time_raw`` (arg max).
    """
    s = smooth(t, eta, window)
    i = int(np.argmax(s))
    if tau is not None:
        s2 = smooth(t, eta, 0.5 * tau)
        tc = _peak_time(t, s2)
        # matched filter sum_t eta(t) sech^2((t - t_c)/tau): the whole pulse votes, the
        # robust arrival time for the celerity (the same bias at both gauges cancels)
        dt = t[1] - t[0]
        lag = np.arange(-int(np.ceil(4 * tau / dt)), int(np.ceil(4 * tau / dt)) + 1) * dt
        kernel = 1.0 / np.cosh(lag / tau) ** 2
        full = np.convolve(eta, kernel[::-1], mode="full")  # (T + L - 1,), kernel centred
        score = full[(len(kernel) - 1) // 2:(len(kernel) - 1) // 2 + len(eta)]
        tm = _peak_time(t, score)
        return {"height": float(s[i]), "height_raw": float(np.max(eta)), "time": tc,
                "time_raw": float(t[int(np.argmax(eta))]), "time_mf": tm}
    half = 0.5 * s[i]
    lo, hi = _above_half(s, i)
    w = s[lo:hi + 1] - half
    tc = float(np.sum(t[lo:hi + 1] * w) / np.sum(w)) if np.sum(w) > 0 else float(t[i])
    return {"height": float(s[i]), "height_raw": float(np.max(eta)), "time": tc,
            "time_raw": float(t[int(np.argmax(eta))])}


def pulse_width(t: np.ndarray, eta: np.ndarray, window: float = 0.05) -> float:
    """Full width at half maximum of a gauge trace's highest pulse, s.

    The time the ``window``-second moving average of ``eta`` stays above half its maximum,
    contiguous around the maximum, with the two half-height crossings interpolated linearly.
    A solitary wave H sech^2((t - t_c)/tau) has 2 arccosh(sqrt 2) tau = 1.7627 tau; a pulse that
    is still forming (or spreading) is wider. t: (T,) s, uniform; eta: (T,) m."""
    s = smooth(np.asarray(t, float), np.asarray(eta, float), window)
    i = int(np.argmax(s))
    half = 0.5 * s[i]
    lo, hi = _above_half(s, i)

    def cross(a, b):  # time where the segment from sample a to sample b meets half
        return t[a] + (half - s[a]) / (s[b] - s[a]) * (t[b] - t[a]) if s[b] != s[a] else t[a]

    t_lo = cross(lo - 1, lo) if lo > 0 else t[0]
    t_hi = cross(hi, hi + 1) if hi < len(s) - 1 else t[-1]
    return float(t_hi - t_lo)


def fit_height(t: np.ndarray, eta: np.ndarray, H: float, h: float, t_c: float,
               g: float = G, theory: str = "boussinesq") -> dict[str, float]:
    """Height of the solitary wave that best fits a gauge record, m.

    Least squares of eta(t) against A sech^2((t - t_a) / tau(A)) over |t - t_c| <= 2 tau(H), where
    tau(A) = 1 / (k(A) c(A)) is the time scale of a solitary wave of height A on depth h: the
    fitted A is a height that the whole pulse votes for, so a particle crossing the gauge column
    (a jump of up to a spacing in the raw trace) or a splash moves it little, where the maximum
    of a short moving average follows such a jump. Grid search: A on [0.3 H, 2 H] and t_a within
    tau(H) / 2 of ``t_c``, then a refinement around the best pair (final steps 0.05 % of H and
    tau / 1600); the record is thinned to at most 400 samples in the window. ``theory`` picks
    k(A) (:func:`~jaxmps.wavemaker.solitary_constants`): the wave the paddle law aims at.

    Returns:
      dict with ``height`` (A, m), ``time`` (t_a, s) and ``rms`` (m, of the fit's residual).
    """
    t, eta = np.asarray(t, float), np.asarray(eta, float)
    k, c, _, _ = solitary_constants(H, h, g, theory)
    tau_h = 1.0 / (k * c)
    win = np.flatnonzero(np.abs(t - t_c) <= 2.0 * tau_h)
    win = win[::max(1, len(win) // 400)]
    tw, ew = t[win], eta[win]

    def best(amps, shifts):
        """(A, t_a, sum of squares) of the grid pair with the least squares."""
        kk, cc, _, _ = solitary_constants(amps, h, g, theory)
        arg = (tw[None, None, :] - shifts[None, :, None]) * (kk * cc)[:, None, None]  # (A, S, T)
        e = np.sum((amps[:, None, None] / np.cosh(arg) ** 2 - ew) ** 2, axis=2)
        ia, js = np.unravel_index(int(np.argmin(e)), e.shape)
        return float(amps[ia]), float(shifts[js]), float(e[ia, js])

    a, ts, _ = best(H * np.arange(0.3, 2.0 + 1e-9, 0.005), t_c + tau_h / 40 * np.arange(-20, 21))
    # refine: 10x finer in A, 40x finer in time, around the coarse optimum
    a, ts, sq = best(a + 0.0005 * H * np.arange(-10, 11), ts + tau_h / 1600 * np.arange(-40, 41))
    return {"height": a, "time": ts, "rms": float(np.sqrt(sq / max(1, len(tw))))}


def profile_metrics(t, eta, H: float, h: float, g: float = G,
                    tail_end: float | None = None, theory: str = "boussinesq") -> dict[str, float]:
    """Crest, shape and tail of one gauge trace against the analytic solitary wave.

    Args:
      t: (T,) s; eta: (T,) m; H, h: target height and depth, m; theory: whose solitary wave
        (k) the trace is read against, ``"boussinesq"`` or ``"rayleigh"`` (the paddle law's).

    Returns:
      dict: ``crest`` (m, see :func:`crest`), ``crest_raw``, ``crest_error`` (relative to H),
      ``crest_time`` (matched-filter peak, :func:`crest`); ``crest_fit`` (m) and
      ``crest_fit_error``: the height of the best-fitting solitary wave (:func:`fit_height`), the
      robust reading of a noisy particle gauge; ``rms`` (m) of eta - H sech^2(k c (t - t_crest)) over
      |t - t_crest| <= 3/(kc) (the analytic wave aligned by its crest) and ``rms_over_H``;
      ``tail`` (m): max |eta| (0.05 s moving average) from t_crest + 3/(kc) (where the analytic
      wave is below 1 % of H) to ``tail_end`` (default 1 s later; end it before a reflection
      arrives), the dispersive tail behind the wave, and ``tail_over_H``; ``noise_ahead`` and
      ``noise_crest`` (m): the residual eta - A sech^2((t - t_a)/tau(A)) from the fitted wave, rms
      over 5 to 3 tau(A) ahead of it (where the wave is below 1 % of A: the water the wave runs
      into) and, for its fast part (the residual minus its tau(A)/2 moving average), across the
      crest |t - t_a| < tau(A). The window ahead is earlier in time as well as in place: where
      the still water's noise grows in time, read a held-paddle record in the same windows
      (``benchmarks/still_water.py``) before blaming the wave. nan where a window holds no sample.
    """
    k, c, _, _ = solitary_constants(H, h, g, theory)
    tau = 1.0 / (k * c)
    a = crest(t, eta, tau=tau)
    win = np.abs(t - a["time"]) <= 3 * tau
    ref = H / np.cosh((t - a["time"]) / tau) ** 2
    rms = float(np.sqrt(np.mean((eta[win] - ref[win]) ** 2)))
    tail_end = a["time"] + 3 * tau + 1.0 if tail_end is None else tail_end
    tail_win = (t > a["time"] + 3 * tau) & (t < tail_end)
    tail = float(np.max(np.abs(smooth(t, eta, 0.05)[tail_win]))) if np.any(tail_win) else float("nan")
    fit = fit_height(t, eta, H, h, a["time"], g, theory)
    ka, ca, _, _ = solitary_constants(fit["height"], h, g, theory)
    tau_a = 1.0 / (ka * ca)
    noise = noise_windows(t, eta - fit["height"] / np.cosh((t - fit["time"]) / tau_a) ** 2,
                          fit["time"], tau_a)
    return {"crest": a["height"], "crest_raw": a["height_raw"], "crest_error": a["height"] / H - 1,
            "crest_fit": fit["height"], "crest_fit_error": fit["height"] / H - 1,
            "crest_time": a["time"], "rms": rms, "rms_over_H": rms / H, "tail": tail,
            "tail_over_H": tail / H, "noise_ahead": noise["ahead"],
            "noise_crest": noise["crest_fast"]}


def noise_windows(t: np.ndarray, x: np.ndarray, t_c: float, tau: float) -> dict[str, float]:
    """rms of a record ``x`` (m, on the uniform times ``t``, s) about a crest at ``t_c`` (s) of
    time scale ``tau`` (s): ``ahead`` over 5 to 3 tau before it, ``crest`` over |t - t_c| < tau,
    and ``crest_fast`` of its fast part there (x minus its tau/2 moving average, :func:`smooth`).
    The windows of ``noise_ahead`` / ``noise_crest`` in :func:`profile_metrics` (x the residual
    from the fitted wave), also read on still-water records. nan where a window is empty."""
    t, x = np.asarray(t, float), np.asarray(x, float)

    def rms(v, w):
        return float(np.sqrt(np.mean(v[w] ** 2))) if np.any(w) else float("nan")

    top = np.abs(t - t_c) < tau
    return {"ahead": rms(x, (t >= t_c - 5 * tau) & (t <= t_c - 3 * tau)), "crest": rms(x, top),
            "crest_fast": rms(x - smooth(t, x, 0.5 * tau), top)}


def wave_metrics(t, eta_a, eta_b, x_a: float, x_b: float, H: float, h: float,
                 g: float = G, tail_end: float | None = None,
                 theory: str = "boussinesq") -> dict[str, float]:
    """:func:`profile_metrics` of the gauge at x_a, plus the celerity between gauges x_a < x_b.

    Returns:
      the keys of :func:`profile_metrics` (at x_a), ``crest_time_a``, ``crest_time_b``,
      ``crest_b``, ``arrival_a``, ``arrival_b`` (matched-filter arrival times, s), ``celerity``
      ((x_b - x_a) over the arrival-time difference, m/s),
      ``celerity_theory`` sqrt(g(h + H)) and ``celerity_error`` (relative).
    """
    k, c, _, _ = solitary_constants(H, h, g, theory)
    m = profile_metrics(t, eta_a, H, h, g, tail_end, theory)
    b = crest(t, eta_b, tau=1.0 / (k * c))
    ta = crest(t, eta_a, tau=1.0 / (k * c))["time_mf"]
    cel = (x_b - x_a) / (b["time_mf"] - ta)
    return {**m, "crest_time_a": m["crest_time"], "crest_time_b": b["time"],
            "arrival_a": ta, "arrival_b": b["time_mf"],
            "crest_b": b["height"], "celerity": cel, "celerity_theory": c,
            "celerity_error": cel / c - 1}


def celerity_fit(t: np.ndarray, traces, xs, H: float, h: float, g: float = G,
                 theory: str = "boussinesq") -> dict:
    """Celerity from the arrival times at several gauges: least squares of t_i = t_0 + x_i / c.

    Two gauges give (x_b - x_a) / (t_b - t_a), and each arrival carries the gauge's own error (a
    particle gauge reads the pulse through the particles that cross its column: ~10 ms at
    dx 0.01, ~1.5 % of the 0.02 m wave's 1.36 s over 2 m). Every gauge between them votes here,
    and the residuals give the fit's own standard error.

    Args:
      t: (T,) s, uniform; traces: (G, T) eta at the gauges, m; xs: (G,) their positions, m
        (G >= 3 for an error estimate); H, h: target height and depth, m (for the matched
        filter's time scale 1/(kc), :func:`crest`, with ``theory``'s k).

    Returns:
      dict with ``celerity`` (m/s), ``celerity_se`` (its standard error, m/s; nan for two
      gauges), ``celerity_theory`` sqrt(g(h + H)), ``celerity_error`` (relative),
      ``arrivals`` (G,) s and ``residuals_ms`` (G,) of the fit, ms.
    """
    k, c, _, _ = solitary_constants(H, h, g, theory)
    xs = np.asarray(xs, float)
    ta = np.array([crest(t, np.asarray(e), tau=1.0 / (k * c))["time_mf"] for e in traces])
    slope, t0 = np.polyfit(xs, ta, 1)
    res = ta - (t0 + slope * xs)
    n = len(xs)
    se = (np.sqrt(np.sum(res**2) / (n - 2) / np.sum((xs - xs.mean())**2)) / slope**2
          if n > 2 else float("nan"))
    return {"celerity": float(1.0 / slope), "celerity_se": float(se), "celerity_theory": c,
            "celerity_error": float(1.0 / slope / c - 1.0), "arrivals": ta.tolist(),
            "residuals_ms": (1000.0 * res).tolist()}


def noise_bias(t: np.ndarray, noise: np.ndarray, H: float, h: float, g: float = G,
               t_from: float = 0.0, every: float = 0.0, theory: str = "boussinesq",
               miss: float = 0.05) -> dict[str, float]:
    """What a gauge's own still-water noise does to the crest and fitted readings of a wave of
    height H (m) on depth h (m): the exact wave H sech^2((t - t_c)/tau) (tau = 1/(kc) with the k
    of ``theory``, the wave the paddle law aims at; t_c mid-window) plus each 4 tau-long piece of
    ``noise`` (m, on the uniform times ``t``, s) that starts at or after ``t_from`` (s), one piece
    every ``every`` seconds (0: every sample), read by :func:`crest` and :func:`fit_height` as the
    runs are.

    Returns:
      dict with ``pieces`` (count), ``crest_mean``, ``crest_min``, ``crest_max`` and ``fit_mean``,
      ``fit_min``, ``fit_max`` (relative errors, e.g. +0.05 = 5 % high), ``crest_miss`` and
      ``fit_miss`` (the fraction of pieces whose reading is off by more than ``miss``, relative),
      and ``crest_clean``, the crest reading's error without noise (the moving average's own
      lowering). Neighbouring pieces overlap: the fractions are of pieces, not of independent
      samples of the noise.

    Raises:
      ValueError: the record after ``t_from`` is shorter than 4 tau.
    """
    t, noise = np.asarray(t, float), np.asarray(noise, float)
    k, c, _, _ = solitary_constants(H, h, g, theory)
    tau = 1.0 / (k * c)
    dt = t[1] - t[0]
    tt = np.arange(0.0, 4.0 * tau + 0.5 * dt, dt)
    tc = tt[len(tt) // 2]
    wave = H / np.cosh((tt - tc) / tau) ** 2
    first = int(np.searchsorted(t, t_from))
    starts = range(first, len(t) - len(tt) + 1, max(1, int(round(every / dt))))
    if len(starts) < 1:
        raise ValueError(f"the noise record after t = {t_from:g} s is shorter than 4 tau = "
                         f"{4 * tau:.3g} s, the window of a wave of H = {H:g} m")
    pieces = [wave + noise[i:i + len(tt)] for i in starts]
    cr = np.array([crest(tt, y, tau=tau)["height"] for y in pieces]) / H - 1
    fit = np.array([fit_height(tt, y, H, h, tc, g, theory)["height"] for y in pieces]) / H - 1
    return {"pieces": len(cr), "crest_mean": float(cr.mean()), "crest_min": float(cr.min()),
            "crest_max": float(cr.max()), "fit_mean": float(fit.mean()),
            "fit_min": float(fit.min()), "fit_max": float(fit.max()),
            "crest_miss": float(np.mean(np.abs(cr) > miss)),
            "fit_miss": float(np.mean(np.abs(fit) > miss)),
            "crest_clean": crest(tt, wave, tau=tau)["height"] / H - 1}


def crest_time(x: float, H: float, h: float, g: float = G, theory: str = "boussinesq") -> float:
    """Time (s) at which the Goring paddle's analytic crest passes x (m): (x + 3.8/k)/c, with the
    k of ``theory`` (``"rayleigh"`` for the rayleigh law)."""
    k, c, _, _ = solitary_constants(H, h, g, theory)
    return (x + 3.8 / k) / c


def tail_window_end(H: float, h: float, flume_length: float, g: float = G,
                    theory: str = "boussinesq") -> float:
    """End of the window in which the trailing tail is read at ``gauge_WH`` (x = 2.0 m), s: 1 s
    after the crest + 3 tau has passed, or 3 tau before the end wall's reflection brings its crest
    back to the gauge, whichever comes first (tau = 1/(kc) of ``theory``'s wave)."""
    k, c, _, _ = solitary_constants(H, h, g, theory)
    tau = 1.0 / (k * c)
    tc = crest_time(GAUGE_WH, H, h, g, theory)
    return min(tc + 3 * tau + 1.0, tc + 2 * (flume_length - GAUGE_WH) / c - 3 * tau)


def wave_readings(run) -> dict | None:
    """The standard readings of a finished flat-bed ``solitary_wave`` run with a height-aimed law.

    By the volume gauges (:class:`~jaxmps.probes.VolumeGauge`), as ``benchmarks/solitary_wave.py``
    reads them: the crest, fitted height and tail at ``gauge_WH`` (x = 2.0 m,
    :func:`profile_metrics`, tail up to :func:`tail_window_end`) and the celerity from there to
    the farthest downstream gauge of ``gauges`` whose record holds the crest + 2 tau before the
    end wall's reflection comes within 2 tau of it (:func:`wave_metrics`; tau = 1/(kc) of the
    law's wave). ``run``: a :class:`~jaxmps.io.Run` (or anything with ``case``, ``settings`` and
    ``probes``).

    Returns:
      None when the run is not such a case; else a dict with ``H``, ``h`` (m), ``theory``,
      ``t_needed`` (s: the crest at 2 m plus 2 tau) and ``complete`` (the run reached it). When
      complete, also the keys of :func:`profile_metrics` for 2 m, ``x_b`` (m, None without a
      downstream gauge the crest has passed), ``celerity`` (m/s or None), ``celerity_theory``
      sqrt(g(h + H)) (m/s) and ``celerity_error`` (relative or None).
    """
    s = run.settings
    if run.case != "solitary_wave" or s.get("bottom") != "flat" or s.get("paddle_law") not in SOLITARY_LAWS:
        return None
    H, h, L, theory = float(s["H"]), float(s["depth_built"]), float(s["flume_length"]), s["wave_theory"]
    k, c, _, _ = solitary_constants(H, h, G, theory)
    tau = 1.0 / (k * c)
    t, v_a = (np.asarray(a, float) for a in run.probes["volume_WH"])
    out = {"H": H, "h": h, "theory": theory, "complete": False,
           "t_needed": crest_time(GAUGE_WH, H, h, theory=theory) + 2 * tau}
    if t[-1] < out["t_needed"]:
        return out

    def usable_until(x):  # the end wall's reflection comes within 2 tau of its crest at x
        return min(t[-1], crest_time(2 * L - x, H, h, theory=theory) - 2 * tau)

    keep = t <= usable_until(GAUGE_WH)
    out.update(complete=True, **profile_metrics(t[keep], v_a[keep], H, h, theory=theory,
                                                tail_end=tail_window_end(H, h, L, G, theory)))
    passed = [(float(x), n) for n, x in enumerate(s["gauges"], 1)
              if x > GAUGE_WH and crest_time(x, H, h, theory=theory) + 2 * tau <= usable_until(x)]
    out.update(x_b=None, celerity=None, celerity_theory=c, celerity_error=None)
    if passed:
        x_b, n = max(passed)
        keep = t <= usable_until(x_b)
        m = wave_metrics(t[keep], v_a[keep], np.asarray(run.probes[f"volume_{n}"][1], float)[keep],
                         GAUGE_WH, x_b, H, h, theory=theory)
        out.update(x_b=x_b, celerity=m["celerity"], celerity_error=m["celerity_error"])
    return out




def mean_record(runs, probe: str) -> tuple[np.ndarray, np.ndarray]:
    """The ensemble-mean record of ``probe`` over ``runs`` (each sampled at its own steps),
    linearly interpolated onto the first run's times up to the shortest run's end: (t, mean),
    s and the probe's units."""
    t0 = np.asarray(runs[0].probes[probe][0], float)
    end = min(float(np.asarray(r.probes[probe][0])[-1]) for r in runs)
    t = t0[t0 <= end + 1e-12]
    vals = [np.interp(t, np.asarray(r.probes[probe][0], float), np.asarray(r.probes[probe][1], float))
            for r in runs]
    return t, np.mean(vals, axis=0)


def ensemble_readings(runs) -> dict | None:
    """:func:`wave_readings` of several realisations of one flume run, and of their mean record.

    The readings of one run scatter with the still water's chaotic noise (at dx 0.01 the 2 m
    crest of the 0.02 m wave by 3 % of H, sd over realisations); their mean over n runs
    scatters by 1/sqrt(n) of that. Reported both ways: the statistics of the runs' own readings
    (mean, sd, standard error sd / sqrt(n)) and the readings of the mean record (every volume
    probe averaged sample by sample, :func:`mean_record`), whose noise is averaged down before
    the crest is read.

    Args:
      runs: finished runs of the same flat-bed ``solitary_wave`` configuration (anything
        :func:`wave_readings` reads), e.g. with steps from :func:`realisation_steps`.

    Returns:
      None when the runs are not such a case; else a dict with ``n``, ``runs`` (each run's
      :func:`wave_readings`), ``complete`` (every run reached the crest + 2 tau at 2 m), and
      when complete ``mean_record`` (the readings of the mean record) and ``stats``: for
      ``crest_error``, ``crest_fit_error`` and ``celerity_error`` (relative) a dict with
      ``values``, ``mean``, ``sd`` (ddof 1; 0 for one run) and ``se``.
    """
    from types import SimpleNamespace

    per = [wave_readings(r) for r in runs]
    if not per or any(w is None for w in per):
        return None
    out = {"n": len(runs), "runs": per, "complete": all(w["complete"] for w in per)}
    if not out["complete"]:
        return out
    names = [k for k in runs[0].probes if k.startswith("volume_")]
    mean = SimpleNamespace(case=runs[0].case, settings=runs[0].settings,
                           probes={k: mean_record(runs, k) for k in names})
    out["mean_record"] = wave_readings(mean)
    stats = {}
    for key in ("crest_error", "crest_fit_error", "celerity_error"):
        v = np.array([w[key] for w in per if w.get(key) is not None], float)
        if len(v) == 0:
            continue
        sd = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
        stats[key] = {"values": v.tolist(), "mean": float(v.mean()), "sd": sd,
                      "se": sd / math.sqrt(len(v))}
    out["stats"] = stats
    return out


def standing_wave_metrics(t: np.ndarray, a: np.ndarray, period: float) -> dict[str, float]:
    """Frequency and damping of a released standing wave from its mode amplitude (``mode`` probe).

    Args:
      t: (T,) s, increasing, starting at the release (t[0] = 0, a[0] the initial amplitude).
      a: (T,) m, the mode-1 amplitude.
      period: the linear theory's period 2 pi / omega, s.

    Returns:
      dict with ``a0`` (m); ``first_zero`` (first down-crossing time over period / 4: 1 when the
      restoring force is right); ``period_ratio`` (twice the time between the first two zero
      crossings over the theory's period; nan if fewer than two); ``trough`` (min of a over
      [0.25, 0.75] periods, over a0: -1 without damping), ``peak`` (max over [0.75, 1.25] periods,
      over a0: +1), and ``decay_per_period`` = 1 - peak (the amplitude lost in the first period).
    """
    t, a = np.asarray(t, float), np.asarray(a, float)
    a0 = float(a[0])
    s = np.sign(a)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    zeros = [float(t[i] - a[i] * (t[i + 1] - t[i]) / (a[i + 1] - a[i])) for i in idx]

    def window(lo, hi, f):
        m = (t >= lo * period) & (t <= hi * period)
        return float(f(a[m]) / a0) if m.any() else float("nan")

    peak = window(0.75, 1.25, np.max)
    return {"a0": a0,
            "first_zero": zeros[0] / (0.25 * period) if zeros else float("nan"),
            "period_ratio": 2.0 * (zeros[1] - zeros[0]) / period if len(zeros) > 1 else float("nan"),
            "trough": window(0.25, 0.75, np.min), "peak": peak, "decay_per_period": 1.0 - peak}


def standing_wave_velocity(position: np.ndarray, a: float, k: float, h: float, g: float = G,
                           x0: float = 0.0, z_bed: float = 0.0) -> np.ndarray:
    """Linear mode-1 standing-wave velocity at the instant the surface is flat, m/s.

    The potential-flow solution eta = a cos(k x') sin(omega t), x' = x - x0, over a bed at
    z_bed: u = -(a omega / sinh kh) sin(k x') cosh(k z'), w = (a omega / sinh kh) cos(k x')
    sinh(k z'), z' = z - z_bed, at t = 0. Started from it on a flat, unstrained lattice, a tank
    measures the wave's frequency with no staircase surface and no strained start.

    Args:
      position: (N, 2) m. a: amplitude the wave will reach, m. k: wavenumber, 1/m. h: depth, m.

    Returns:
      (N, 2) velocity, m/s (divergence-free, w = eta_t at z' = h).
    """
    x = np.asarray(position, float)
    amp = a * standing_wave_frequency(k, h, g) / math.sinh(k * h)
    xp, zp = k * (x[:, 0] - x0), k * (x[:, 1] - z_bed)
    return np.stack([-amp * np.sin(xp) * np.cosh(zp), amp * np.cos(xp) * np.sinh(zp)], axis=1)


def damped_mode_fit(t: np.ndarray, a: np.ndarray, omega: float) -> dict[str, float]:
    """Least-squares fit of a mode record to A exp(-lambda t) cos(w t + phi) + B.

    Every sample votes for the frequency, so it needs no clean zero crossings.

    Args:
      t: (T,) s; a: (T,) m; omega: the theory's angular frequency, rad/s (the starting guess).

    Returns:
      dict with ``omega_ratio`` (w / omega), ``decay_rate`` (lambda, 1/s), ``amplitude`` (A, m),
      ``offset`` (B, m) and ``rms`` (m, of the residual).
    """
    from scipy.optimize import curve_fit

    t, a = np.asarray(t, float), np.asarray(a, float)

    def f(t, A, lam, w, phi, B):
        return A * np.exp(-lam * t) * np.cos(w * t + phi) + B

    # the phase guess from the record's first quarter period: cos (rest start) or -sin
    q = t <= 0.25 * 2.0 * math.pi / omega
    phi0 = 0.0 if abs(a[q][0]) >= 0.5 * np.max(np.abs(a[q])) else -0.5 * math.pi
    p, _ = curve_fit(f, t, a, p0=(float(np.max(np.abs(a))), 0.0, omega, phi0, 0.0), maxfev=20000)
    A, lam, w, phi, B = p
    if A < 0:
        A, phi = -A, phi + math.pi
    return {"omega_ratio": float(w / omega), "decay_rate": float(lam), "amplitude": float(A),
            "offset": float(B), "rms": float(np.sqrt(np.mean((f(t, *p) - a) ** 2)))}


def summary_line(run) -> str | None:
    """The solitary-wave readings (:func:`wave_readings`) as one line, or None for other cases."""
    w = wave_readings(run)
    if w is None:
        return None
    head = f"solitary wave H = {w['H']:g} m on h = {w['h']:g} m ({w['theory']}), volume gauges:"
    if not w["complete"]:
        return (f"{head} the readings need the crest 2 tau past x = {GAUGE_WH:g} m, about "
                f"{w['t_needed']:.2f} s: run to --t-end {w['t_needed']:.2f} or later")
    line = (f"{head} crest at x = {GAUGE_WH:g} m {w['crest']:.4f} m ({100 * w['crest_error']:+.1f} % of H), "
            f"fitted {w['crest_fit']:.4f} m ({100 * w['crest_fit_error']:+.1f} %)")
    if w["x_b"] is None:
        line += "; no downstream gauge passed yet for the celerity"
    else:
        line += (f"; celerity {GAUGE_WH:g} -> {w['x_b']:g} m {w['celerity']:.3f} m/s against "
                 f"sqrt(g(h + H)) = {w['celerity_theory']:.3f} m/s ({100 * w['celerity_error']:+.1f} %)")
    if abs(w["crest_error"]) > 0.05 and not run.settings.get("grad_correction"):
        # the study's gradient gives free-surface particles half their support: say what works
        line += ("; with the study's gradient the wave loses 15-22 % of H by 2 m at dx 0.01, "
                 "--preset corrected is the validated setting (docs/results/solitary_wave.md)")
    return line


def ensemble_line(e) -> str | None:
    """The solitary-wave readings of several realisations (:func:`ensemble_readings`) as one
    line, or None for other cases."""
    if e is None:
        return None
    head = f"{e['n']} realisations, volume gauges:"
    if not e["complete"]:
        return f"{head} not every run reached the crest 2 tau past x = 2 m (see the lines above)"

    def stat(key, what):
        st = e["stats"].get(key)
        if st is None:
            return None
        return (f"{what} {100 * st['mean']:+.1f} % (sd {100 * st['sd']:.1f}, standard error "
                f"{100 * st['se']:.1f}; runs " + " ".join(f"{100 * v:+.1f}" for v in st["values"]) + ")")

    parts = [p for p in (stat("crest_error", "crest at x = 2 m"),
                         stat("crest_fit_error", "fitted height"),
                         stat("celerity_error", "celerity")) if p]
    m = e["mean_record"]
    mean = f"the mean record: crest {100 * m['crest_error']:+.1f} %, fitted {100 * m['crest_fit_error']:+.1f} %"
    if m.get("celerity_error") is not None:
        mean += f", celerity {100 * m['celerity_error']:+.1f} %"
    return f"{head} " + "; ".join(parts) + f"; {mean}"


def ensemble_summary(runs) -> str | None:
    """:func:`ensemble_line` of the runs' :func:`ensemble_readings`: the solitary-wave case's
    readings of several realisations, printed by ``jaxmps run --realisations``."""
    return ensemble_line(ensemble_readings(runs))
