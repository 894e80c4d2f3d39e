"""Readings of the tsunami runup benchmarks: the plane beach (NTHMP BP4) and the composite beach
(NTHMP BP5), against their laboratory data (bundled in :mod:`jaxmps.data`, folder ``runup/``).

Conventions of the benchmarks (Synolakis 1987): lengths in units of the still depth d, time
t* = t sqrt(g/d), x measured from the still shoreline, positive offshore. The BP4 reference
time origin puts the crest of a solitary wave of height H at X1 = X0 + L offshore, X0 = d cot beta
the toe, L = arccosh(sqrt(20)) / gamma, gamma = sqrt(3H / (4d)) (the half-length beyond which
the wave is below 5 % of H). A paddle-made wave has its own clock: :func:`profile_readings`
matches the crest position of the first measured profile and states the shift.

The runup law of non-breaking solitary waves (Synolakis 1987, eq. 4.5):
R/d = 2.831 sqrt(cot beta) (H/d)^(5/4).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from jaxmps import data
from jaxmps.core.constants import G

LAB_RUNUP = "runup/synolakis1987_lab_runup_plane_beach_1to19.85"
BP4_PROFILES = {0.30: "runup/synolakis1987_bp4_profiles_Hd0.30", 0.0185: "runup/synolakis1987_bp4_profiles_Hd0.0185"}
#: H/d above which a solitary wave breaks on the 1:19.85 beach (the lab file's header; Synolakis
#: 1987): the runup law is for the waves below it
BREAKING_ONSET = 0.045
#: fluid neighbours within the PND radius that make a particle part of the connected water
#: (the probes' rule, :class:`jaxmps.cases.probes.WaveGauge`)
MIN_NEIGHBORS = 3


def runup_law(H_over_d, cot_beta: float = 19.85):
    """R/d of a non-breaking solitary wave on a plane beach (Synolakis 1987)."""
    return 2.831 * math.sqrt(cot_beta) * np.asarray(H_over_d, float) ** 1.25


def lab_runup() -> np.ndarray:
    """(77, 2) measured (H/d, R/d) on the 1:19.85 beach (Synolakis 1987)."""
    _, v = data.load(LAB_RUNUP)
    return v[:, :2]


def lab_trend(H_over_d, width: float = 0.35) -> tuple[np.ndarray, np.ndarray]:
    """The lab points' trend R/d at ``H_over_d`` and the points' rms scatter about it there.

    A local linear fit of ln R on ln H with Gaussian weights of standard deviation ``width`` in
    ln(H/d) (0.35: about +-40 % in H), so the trend follows both the non-breaking law's slope 5/4
    and the flatter breaking branch above H/d ~ 0.045 without assuming where one ends.

    Returns:
      (trend R/d, scatter as a fraction of the trend), both shaped like ``H_over_d``.
    """
    pts = lab_runup()
    lx, ly = np.log(pts[:, 0]), np.log(pts[:, 1])
    q = np.atleast_1d(np.log(np.asarray(H_over_d, float)))
    trend, scatter = np.empty_like(q), np.empty_like(q)
    for n, x in enumerate(q):
        w = np.exp(-0.5 * ((lx - x) / width) ** 2)
        A = np.stack([np.ones_like(lx), lx - x], 1) * np.sqrt(w)[:, None]
        coef = np.linalg.lstsq(A, ly * np.sqrt(w), rcond=None)[0]
        trend[n] = math.exp(coef[0])
        res = ly - (coef[0] + coef[1] * (lx - x))
        scatter[n] = math.sqrt(np.sum(w * res**2) / np.sum(w))
    shape = np.shape(H_over_d)
    return trend.reshape(shape), scatter.reshape(shape)


def bp4_origin(H_over_d: float, cot_beta: float = 19.85) -> float:
    """X1 / d = X0/d + L/d: the crest's offshore distance from the shoreline at t* = 0."""
    gamma = math.sqrt(0.75 * H_over_d)
    return cot_beta + math.acosh(math.sqrt(20.0)) / gamma


def bp4_profiles(H_over_d: float) -> dict[float, np.ndarray]:
    """The measured BP4 profiles: t* -> (n, 2) (x/d offshore of the shoreline, eta/d), sorted by x."""
    _, v = data.load(BP4_PROFILES[H_over_d])
    out = {}
    for ts in np.unique(v[:, 0]):
        p = v[v[:, 0] == ts][:, 1:]
        out[float(ts)] = p[np.argsort(p[:, 0])]
    return out


def surface(position: np.ndarray, fluid: np.ndarray, l0: float, x_bins: np.ndarray,
            radius: float = 2.1) -> np.ndarray:
    """Free-surface height z (m) over bins of x (edges ``x_bins``, m): the highest fluid particle
    of each bin with at least :data:`MIN_NEIGHBORS` fluid neighbours within ``radius`` l0
    (connected water, not splash); NaN for a bin with none (dry).

    Args:
      position: (N, 2) particle positions of one frame, m; fluid: (N,) bool.
    """
    p = position[fluid]
    tree = cKDTree(p)
    count = np.array([len(n) - 1 for n in tree.query_ball_point(p, radius * l0)])
    p = p[count >= MIN_NEIGHBORS]
    b = np.digitize(p[:, 0], x_bins) - 1
    z = np.full(len(x_bins) - 1, np.nan)
    ok = (b >= 0) & (b < len(z))
    np.fmax.at(z, b[ok], p[ok, 1])
    return z


def crest_x(x: np.ndarray, eta: np.ndarray) -> float:
    """x of the highest eta (parabola through the three samples around the maximum)."""
    ok = np.isfinite(eta)
    x, eta = x[ok], eta[ok]
    i = int(np.argmax(eta))
    if 0 < i < len(x) - 1:
        y0, y1, y2 = eta[i - 1:i + 2]
        den = y0 - 2 * y1 + y2
        if den < 0:
            return float(x[i] + 0.5 * (y0 - y2) / den * 0.5 * (x[i + 1] - x[i - 1]))
    return float(x[i])


def profile_readings(run, H_over_d: float | None = None) -> dict:
    """Model profiles of a ``plane_beach`` run against the measured BP4 profiles.

    The model's clock is matched to the benchmark's by the crest position of the first measured
    profile: t*_model = (t - t_s) sqrt(g/d), where t_s is the time at which the model's crest
    (highest connected particle offshore of the shoreline) reaches the first profile's crest. The
    nominal origin, the model's crest passing X1 (:func:`bp4_origin`), is reported beside it as
    ``shift`` (t* units). Errors are over the measured points where the model has water (eta/d),
    in units of d and of H.

    Returns:
      dict with ``H_over_d`` (the benchmark's), ``shift``, ``t_s`` (s), and per profile t*:
      ``rmse``, ``max`` (eta/d), ``rmse_H`` (RMSE / (H/d)), ``n`` (points compared), ``model``
      ((m, 2) x/d, eta/d of the model's surface).
    """
    s, fr = run.settings, run.frames
    d, l0, x_shore = float(s["depth_built"]), float(s["dx"]), float(s["shore_x"])
    hd = H_over_d if H_over_d is not None else min(BP4_PROFILES, key=lambda k: abs(k - s["H_over_d"]))
    meas = bp4_profiles(hd)
    fluid = run.kind == 0
    x_far = x_shore - (bp4_origin(hd, float(s["slope"])) + 3.0) * d  # 3 d offshore of X1
    edges = np.arange(max(x_far, 2.0 * l0), x_shore + 0.5 * d * float(s["slope"]), 2.0 * l0)
    xc = 0.5 * (edges[1:] + edges[:-1])
    xd = (x_shore - xc) / d  # offshore distance, in d
    times = np.asarray(fr["time"])
    prof = [(surface(fr["position"][k], fluid & fr["active"][k], l0, edges) - d) / d for k in range(len(times))]
    # x/d of the crest in each frame where a wave stands out (above half its height)
    crests = np.array([crest_x(xd, e) if np.nanmax(e) > 0.5 * hd else np.nan for e in prof])
    t_first = min(meas)
    target = crest_x(meas[t_first][:, 0], meas[t_first][:, 1])
    tscale = math.sqrt(d / G)

    def passing(x_target):  # first frame interval in which the crest moves inshore of x_target
        with np.errstate(invalid="ignore"):
            k = np.nonzero((crests[:-1] >= x_target) & (crests[1:] < x_target))[0]
        if len(k) == 0:
            return None
        k = k[0]
        f = (crests[k] - x_target) / (crests[k] - crests[k + 1])
        return times[k] + f * (times[k + 1] - times[k])

    t_match = passing(target)
    t_nominal = passing(bp4_origin(hd, float(s["slope"])))
    out = {"H_over_d": hd, "t_match": t_match, "profiles": {}}
    if t_match is None:
        return {**out, "complete": False}
    t_s = t_match - t_first * tscale
    out.update(t_s=t_s, shift=None if t_nominal is None else (t_s - t_nominal) / tscale, complete=True)
    for ts, m in meas.items():
        t = t_s + ts * tscale
        if t > times[-1]:
            out["complete"] = False
            continue
        k = int(np.argmin(np.abs(times - t)))
        e = prof[k]
        ok = np.isfinite(e)
        model = np.stack([xd[ok], e[ok]], 1)[::-1]
        em = np.interp(m[:, 0], model[:, 0], model[:, 1], left=np.nan, right=np.nan)
        use = np.isfinite(em)
        err = em[use] - m[use, 1]
        out["profiles"][ts] = {"rmse": float(np.sqrt(np.mean(err**2))), "max": float(np.max(np.abs(err))),
                               "rmse_H": float(np.sqrt(np.mean(err**2)) / hd), "n": int(use.sum()),
                               "frame_time": float(times[k]), "model": model}
    return out


def incident_height(run, gauge: str = "volume_H") -> float:
    """The incident wave height at the flat-bed gauge, m: the record's first maximum before the
    shoreline's runup (the gauge later sees the reflected wave)."""
    t, v = (np.asarray(a, float) for a in run.probes[gauge])
    return float(np.max(v[: max(int(np.argmax(run.probes["runup"][1])), 1)]))


def runup_readings(run) -> dict:
    """Maximum runup of a ``plane_beach`` run: R (m), R/d, the actual incident H/d (flat-bed
    volume gauge), the lab trend at that H/d and the non-breaking law, with their errors."""
    s = run.settings
    d = float(s["depth_built"])
    t, r = (np.asarray(a, float) for a in run.probes["runup"])
    R = float(np.max(r))
    H = incident_height(run)
    trend, scatter = lab_trend(H / d)
    law = float(runup_law(H / d, float(s["slope"])))
    return {"R": R, "R_over_d": R / d, "t_max": float(t[int(np.argmax(r))]), "H": H, "H_over_d": H / d,
            "trend": float(trend), "trend_scatter": float(scatter), "error_trend": R / d / float(trend) - 1.0,
            "law": law, "error_law": R / d / law - 1.0,
            "beach_top_reached": R >= float(s["beach_top"]) - 2.0 * float(s["dx"])}


def summary_line(run) -> str | None:
    """The plane beach's maximum runup against the lab trend, as one line (None for other cases)."""
    if run.case != "plane_beach" or "runup" not in run.probes:
        return None
    t = np.asarray(run.probes["runup"][0])
    if len(t) < 2 or t[-1] < run.settings["toe"] / run.settings["celerity"]:
        return "plane beach: the run ended before the wave reached the beach: no runup reading"
    r = runup_readings(run)
    line = (f"plane beach: incident H/d = {r['H_over_d']:.3f} (volume_H), maximum runup R/d = "
            f"{r['R_over_d']:.3f} at t = {r['t_max']:.2f} s; Synolakis's lab trend {r['trend']:.3f} "
            f"({100 * r['error_trend']:+.1f} %)")
    if r["H_over_d"] <= BREAKING_ONSET:
        line += f", non-breaking law {r['law']:.3f} ({100 * r['error_law']:+.1f} %)"
    if r["beach_top_reached"]:
        line += "; the water reached the top of the beach: raise beach_top"
    return line


def gauge_readings(t_model, eta_model, t_lab, eta_lab, window: float = 2.0) -> dict:
    """A model gauge record against a measured one on the same clock (s), elevations in m.

    First wave: from the measured arrival - ``window`` (s) to the measured peak + ``window`` (later
    peaks are reflections). Arrival: the first time in it that eta exceeds 20 % of the record's
    peak in it (the model's searched in the same window, so a drift of the still level before
    the wave does not read as an arrival). Peak: the largest eta in it. RMSE over it.
    """
    t_model, eta_model, t_lab, eta_lab = (np.asarray(a, float) for a in (t_model, eta_model, t_lab, eta_lab))
    k = int(np.argmax(eta_lab))
    t_peak = t_lab[k]
    lab_peak = float(eta_lab[k])

    def arrival(t, e, peak):
        i = np.nonzero(e >= 0.2 * peak)[0]
        return float(t[i[0]]) if len(i) else None

    a_lab = arrival(t_lab, eta_lab, lab_peak)
    t0 = (a_lab if a_lab is not None else t_peak) - window
    first = (t_model >= t0) & (t_model <= t_peak + window)
    model_peak = float(np.max(eta_model[first])) if first.any() else float("nan")
    a_model = arrival(t_model[first], eta_model[first], model_peak) if first.any() else None
    w = (t_lab >= t0) & (t_lab <= t_peak + window) & (t_lab <= t_model[-1])
    em = np.interp(t_lab[w], t_model, eta_model)
    rmse = float(np.sqrt(np.mean((em - eta_lab[w]) ** 2))) if w.any() else float("nan")
    return {"lab_peak": lab_peak, "model_peak": model_peak, "peak_error": model_peak / lab_peak - 1.0,
            "lab_arrival": a_lab, "model_arrival": a_model,
            "arrival_error": None if a_lab is None or a_model is None else a_model - a_lab,
            "rmse": rmse, "rmse_peak": rmse / lab_peak}


COMPOSITE_GAUGES = "runup/briggs1995_composite_beach_gauges_case{case}"
COMPOSITE_WALL = "runup/briggs1995_composite_beach_wall_runup"


def wall_runup_lab(case: str) -> float:
    """The measured maximum runup on the composite beach's wall for case A, B or C, m."""
    rows = [line.strip().split(",") for line in open(data.path(COMPOSITE_WALL))
            if line.strip() and not line.startswith("#")]
    head = rows[0]
    for r in rows[1:]:
        if r[head.index("case")] == case:
            return float(r[head.index("R_cm")]) / 100.0
    raise KeyError(f"no case {case!r} in {COMPOSITE_WALL}")


def composite_readings(run, probe: str = "volume") -> dict | None:
    """A ``composite_beach`` run against Briggs et al. (1995): for gauges 4-10 the
    :func:`gauge_readings` of the model's ``<probe>_<n>`` record on the lab clock (t +
    ``lab_time_offset``) against the measured one, and the maximum wall runup against the
    measured (m). None for other cases."""
    if run.case != "composite_beach":
        return None
    s = run.settings
    case, offset = s["case"], float(s["lab_time_offset"])
    header, lab = data.load(COMPOSITE_GAUGES.format(case=case))
    out = {"case": case, "gauges": {}}
    for n in range(4, 11):
        name = f"{probe}_{n}"
        if name not in run.probes:
            continue
        t, v = (np.asarray(a, float) for a in run.probes[name])
        col = header.index(f"G{n}_m")
        if t[-1] + offset < lab[int(np.argmax(lab[:, col])), 0]:
            continue  # the run ended before the measured peak
        out["gauges"][n] = gauge_readings(t + offset, v, lab[:, 0], lab[:, col])
    R_lab = wall_runup_lab(case)
    t, r = (np.asarray(a, float) for a in run.probes["wall_runup"])
    R = float(np.max(r))
    out.update(wall_runup=R, wall_runup_lab=R_lab, wall_runup_error=R / R_lab - 1.0,
               wall_runup_time=float(t[int(np.argmax(r))]) + offset)
    return out


def composite_line(run) -> str | None:
    """:func:`composite_readings` as one line of the run summary (None for other cases)."""
    r = composite_readings(run)
    if r is None:
        return None
    peaks = " ".join(f"G{n} {100 * g['peak_error']:+.0f}%" for n, g in r["gauges"].items())
    return (f"composite beach case {r['case']}: wall runup {100 * r['wall_runup']:.1f} cm against the "
            f"measured {100 * r['wall_runup_lab']:.2f} cm ({100 * r['wall_runup_error']:+.1f} %); first-wave "
            f"peaks (volume gauges) against Briggs et al. (1995): {peaks or 'none reached yet'}")
