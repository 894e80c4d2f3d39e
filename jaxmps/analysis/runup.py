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
from jaxmps.core.state import Kind

LAB_RUNUP = "runup/synolakis1987_lab_runup_plane_beach_1to19.85"
#: the beach slope (cot beta) of the laboratory data
LAB_SLOPE = 19.85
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
            radius: float) -> np.ndarray:
    """Free-surface height z (m) over bins of x (edges ``x_bins``, m): the highest fluid particle
    of each bin with at least :data:`MIN_NEIGHBORS` fluid neighbours within ``radius`` l0 (the
    PND radius ``re_pnd``, as the probes count them: connected water, not splash); NaN for a bin
    with none (dry).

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
    if 0 < i < len(x) - 1:  # vertex of the parabola through three (unevenly spaced) samples
        (x0, x1, x2), (y0, y1, y2) = x[i - 1:i + 2], eta[i - 1:i + 2]
        a = ((y2 - y1) / (x2 - x1) - (y1 - y0) / (x1 - x0)) / (x2 - x0)
        if a < 0:
            b = (y1 - y0) / (x1 - x0) - a * (x0 + x1)
            return float(np.clip(-b / (2 * a), min(x0, x2), max(x0, x2)))
    return float(x[i])


#: particle spacings per wave height for a resolved profile (the crest then spans several layers of
#: particles; the non-breaking H/d = 0.0185 case at d = 0.16 m needs dx <= 0.6 mm)
MIN_SPACINGS_PER_H = 5.0


def profile_readings(run, H_over_d: float | None = None) -> dict:
    """Model profiles of a ``plane_beach`` run against the measured BP4 profiles.

    The model's clock is matched to the benchmark's by the crest position of the first measured
    profile: t*_model = (t - t_s) sqrt(g/d), where t_s is the time at which the model's crest
    (highest connected particle offshore of the shoreline) reaches the first profile's crest. The
    nominal origin, the model's crest passing X1 (:func:`bp4_origin`), is reported beside it as
    ``shift`` (t* units). Errors are over the measured points where the model has water (eta/d),
    in units of d and of H. A wave lower than one particle spacing is not compared (``note``
    says so and the spacing it needs).

    Returns:
      dict with ``H_over_d`` (the benchmark's), ``shift``, ``t_s`` (s), and per profile t*:
      ``rmse``, ``max`` (eta/d), ``rmse_H`` (RMSE / (H/d)), ``n`` (points compared), ``model``
      ((m, 2) x/d, eta/d of the model's surface).
    """
    s, fr = run.settings, run.frames
    d, l0, x_shore = float(s["depth_built"]), float(s["dx"]), float(s["shore_x"])
    hd = H_over_d if H_over_d is not None else min(BP4_PROFILES, key=lambda k: abs(k - s["H_over_d"]))
    if abs(s["H_over_d"] / hd - 1.0) > 0.1 or abs(float(s["slope"]) - LAB_SLOPE) > 1e-6:
        return {"H_over_d": hd, "t_match": None, "profiles": {}, "complete": False,
                "note": f"no BP4 profiles for H/d = {s['H_over_d']:.3g} on 1:{s['slope']:g}"}
    if hd * d < l0:  # a crest below one particle spacing is the still surface's noise, not a wave
        return {"H_over_d": hd, "t_match": None, "profiles": {}, "complete": False,
                "note": f"no profile compared: the wave (H = {hd * d / l0:.2f} dx) is below one particle "
                        f"spacing, so its crest cannot be told from the surface's noise; it needs "
                        f"dx <= {hd * d / MIN_SPACINGS_PER_H:.2g} m"}
    meas = bp4_profiles(hd)
    fluid = run.kind == Kind.FLUID
    x_far = x_shore - (bp4_origin(hd, float(s["slope"])) + 3.0) * d  # 3 d offshore of X1
    edges = np.arange(max(x_far, 2.0 * l0), x_shore + 0.5 * d * float(s["slope"]), 2.0 * l0)
    xc = 0.5 * (edges[1:] + edges[:-1])
    xd = (x_shore - xc) / d  # offshore distance, in d
    times = np.asarray(fr["time"])
    radius = float(s["re_pnd"])
    prof = [(surface(fr["position"][k], fluid & fr["active"][k], l0, edges, radius) - d) / d
            for k in range(len(times))]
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
        em = np.interp(m[:, 0], model[:, 0], model[:, 1], left=np.nan, right=np.nan) if len(model) else m[:, 0] * np.nan
        use = np.isfinite(em)
        if not use.any():
            continue
        err = em[use] - m[use, 1]
        out["profiles"][ts] = {"rmse": float(np.sqrt(np.mean(err**2))), "max": float(np.max(np.abs(err))),
                               "rmse_H": float(np.sqrt(np.mean(err**2)) / hd), "n": int(use.sum()),
                               "frame_time": float(times[k]), "model": model}
    return out


def incident_height(run, t_before: float, gauge: str = "volume_H") -> float:
    """The incident wave height at the flat-bed gauge, m: the record's maximum before
    ``t_before`` (s; the gauge later sees the wave reflected from the beach)."""
    t, v = (np.asarray(a, float) for a in run.probes[gauge])
    before = t <= t_before
    return float(np.max(v[before])) if before.any() else float("nan")


def runup_readings(run) -> dict:
    """Maximum runup of a ``plane_beach`` run: R (m), R/d, the actual incident H/d (flat-bed
    volume gauge, before the maximum runup), the lab trend at that H/d (on the lab's 1:19.85
    beach only; NaN on another) and the non-breaking law, with their errors. ``complete`` is
    False when the runup never rose or was still rising in the run's last 2 % (too short a run):
    then R is a lower bound.

    R is the highest bed elevation the ``shoreline`` reached above the shoreline the still water
    settled to before the wave arrived; ``R_probe`` is the ``runup`` probe's maximum (from the
    reading at t = 0) and ``settling`` (in d) how far the shoreline's bed level moved in between.
    """
    s = run.settings
    d = float(s["depth_built"])
    t, r = (np.asarray(a, float) for a in run.probes["runup"])
    k = int(np.argmax(r))
    R_probe = float(r[k])
    complete = R_probe > 0 and k < int(0.98 * (len(r) - 1))
    H = incident_height(run, float(t[k]) if R_probe > 0 else float(t[-1]))
    hd = H / d if H > 0 else float("nan")
    # the still water settles in the first second (the near-bed particles start 0.75-1.75 dx off
    # the sloping wall layers): the runup is measured from the shoreline it settled to, the
    # median over 0.5 s up to the incident wave's arrival at the flat-bed gauge
    ts, xs = (np.asarray(a, float) for a in run.probes["shoreline"])
    tv, v = (np.asarray(a, float) for a in run.probes["volume_H"])
    arrive = tv[np.argmax(v >= 0.2 * H)] if H > 0 and np.any(v >= 0.2 * H) else tv[-1]
    calm = (ts >= min(0.5, 0.5 * arrive)) & (ts <= arrive)
    x_settled = float(np.median(xs[calm])) if calm.any() else float(xs[0])
    bed_x, bed_z = np.asarray(s["bed_x"], float), np.asarray(s["bed_z"], float)
    z_settled = float(np.interp(x_settled, bed_x, bed_z))
    R = float(np.max(np.interp(xs, bed_x, bed_z))) - z_settled
    trend, scatter = (lab_trend(hd) if abs(float(s["slope"]) - LAB_SLOPE) < 1e-6 and np.isfinite(hd)
                      else (np.nan, np.nan))
    law = float(runup_law(hd, float(s["slope"]))) if np.isfinite(hd) else float("nan")
    return {"R": R, "R_over_d": R / d, "R_probe": R_probe, "settling": (z_settled - float(s["still_bed"])) / d,
            "t_max": float(t[k]), "H": H, "H_over_d": hd, "complete": complete,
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
            f"{r['R_over_d']:.3f} at t = {r['t_max']:.2f} s")
    if np.isfinite(r["trend"]):
        line += f"; Synolakis's lab trend {r['trend']:.3f} ({100 * r['error_trend']:+.1f} %)"
    if not r["complete"]:
        line += "; the runup was still rising at the end: run longer (--t-end)"
    if r["H_over_d"] <= BREAKING_ONSET:
        line += f", non-breaking law {r['law']:.3f} ({100 * r['error_law']:+.1f} %)"
    if r["beach_top_reached"]:
        line += "; the water reached the top of the beach: raise beach_top"
    return line


#: a measured wave is compared only where it is this many times the model gauge's still-water
#: noise (standard deviation); 3: the wave's crest then stands clear of the noise's peaks
NOISE_RATIO = 3.0


def gauge_readings(t_model, eta_model, t_lab, eta_lab, window: float = 2.0) -> dict:
    """A model gauge record against a measured one on the same clock (s), elevations in m.

    Arrival: the first time the measured record exceeds 20 % of its maximum. First wave: the
    measured record from its arrival to ``window`` (s) after it (a reflection from the beach or
    the wall comes later, and may be higher). The model's arrival is its first crossing of 20 % of
    its own first-wave peak, both searched from the measured arrival - ``window`` to the measured
    arrival + 2 ``window`` (so neither a drift of the still level long before the wave nor a later
    reflection reads as the wave). RMSE: from the measured arrival - ``window`` to its first-wave
    peak + ``window``. ``noise``: the model record's standard deviation before that search (its
    still water's noise); ``resolved``: the measured wave is at least NOISE_RATIO times it (else
    the model's peak and arrival are of its noise, not of the wave).
    """
    t_model, eta_model, t_lab, eta_lab = (np.asarray(a, float) for a in (t_model, eta_model, t_lab, eta_lab))
    over = np.nonzero(eta_lab >= 0.2 * np.max(eta_lab))[0]
    a_lab = float(t_lab[over[0]])
    first = (t_lab >= a_lab) & (t_lab <= a_lab + window)
    k = int(np.argmax(np.where(first, eta_lab, -np.inf)))
    t_peak, lab_peak = float(t_lab[k]), float(eta_lab[k])
    search = (t_model >= a_lab - window) & (t_model <= a_lab + 2 * window)
    if search.any():
        model_peak = float(np.max(eta_model[search]))
        i = np.nonzero(search & (eta_model >= 0.2 * model_peak))[0]
        a_model = float(t_model[i[0]]) if len(i) else None
    else:
        model_peak, a_model = float("nan"), None
    still = t_model < a_lab - window
    noise = float(np.std(eta_model[still])) if still.sum() > 1 else float("nan")
    w = (t_lab >= a_lab - window) & (t_lab <= t_peak + window) & (t_lab <= t_model[-1])
    em = np.interp(t_lab[w], t_model, eta_model)
    rmse = float(np.sqrt(np.mean((em - eta_lab[w]) ** 2))) if w.any() else float("nan")
    return {"lab_peak": lab_peak, "lab_peak_time": t_peak, "model_peak": model_peak,
            "peak_error": model_peak / lab_peak - 1.0, "lab_arrival": a_lab, "model_arrival": a_model,
            "arrival_error": None if a_model is None else a_model - a_lab,
            "rmse": rmse, "rmse_peak": rmse / lab_peak, "noise": noise,
            "resolved": bool(lab_peak >= NOISE_RATIO * noise)}


COMPOSITE_GAUGES = "runup/briggs1995_composite_beach_gauges_case{case}"
COMPOSITE_WALL = "runup/briggs1995_composite_beach_wall_runup"


def wall_runup_lab(case: str) -> float:
    """The measured maximum runup on the composite beach's wall for case A, B or C, m."""
    _, rows = data.rows(COMPOSITE_WALL)
    for r in rows:
        if r["case"] == case:
            return float(r["R_cm"]) / 100.0
    raise KeyError(f"no case {case!r} in {COMPOSITE_WALL}")


def composite_readings(run, probe: str = "volume") -> dict | None:
    """A ``composite_beach`` run against Briggs et al. (1995): for gauges 4-10 the
    :func:`gauge_readings` of the model's ``<probe>_<n>`` record on the lab clock (t +
    ``lab_time_offset``) against the measured one, and the maximum wall runup against the
    measured (m), with ``wall_noise`` (the highest wall reading before the wave, splash) and
    ``wall_resolved`` (the measured runup at least twice that). None for other cases."""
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
        g = gauge_readings(t + offset, v, lab[:, 0], lab[:, col])
        if t[-1] + offset < g["lab_peak_time"] + 1.0:
            continue  # the run ended before the measured first wave had passed
        out["gauges"][n] = g
    R_lab = wall_runup_lab(case)
    t, r = (np.asarray(a, float) for a in run.probes["wall_runup"])
    R = float(np.max(r))
    # the wall's runup follows the first wave at the last gauge, 0.43 m before the wall
    reached = 10 in out["gauges"]
    # splash at the wall before the wave: the probe's noise floor (the runup is read only above it)
    before = t + offset < (out["gauges"][10]["lab_arrival"] - 2.0 if reached else -np.inf)
    floor = float(np.max(r[before])) if before.any() else float("nan")
    out.update(wall_runup=R if reached else float("nan"), wall_runup_lab=R_lab,
               wall_runup_error=R / R_lab - 1.0 if reached else float("nan"),
               wall_runup_time=float(t[int(np.argmax(r))]) + offset, wall_noise=floor,
               wall_resolved=bool(reached and R_lab >= 2.0 * floor))
    return out


def composite_line(run) -> str | None:
    """:func:`composite_readings` as one line of the run summary (None for other cases)."""
    r = composite_readings(run)
    if r is None:
        return None
    peaks = " ".join(f"G{n} {100 * g['peak_error']:+.0f}%" for n, g in r["gauges"].items())
    wall = (f"wall runup {100 * r['wall_runup']:.1f} cm against the measured {100 * r['wall_runup_lab']:.2f} cm "
            f"({100 * r['wall_runup_error']:+.1f} %)" if np.isfinite(r["wall_runup"]) else
            "the run ended before the first wave passed gauge 10: no wall runup reading (run longer)")
    return (f"composite beach case {r['case']}: {wall}; first-wave peaks (volume gauges) against "
            f"Briggs et al. (1995): {peaks or 'none reached yet'}")
