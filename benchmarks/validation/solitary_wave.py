"""Solitary waves from the piston paddle (``paddle_law=rayleigh``, the case default, or ``goring``)
against first-order solitary-wave theory (Rayleigh's or Boussinesq's wave, the one the law aims at),
and the study's Fig. 4 analogue (computed vs target crest height, BP vs IP1).

Measures, for each model and target height H (``--sweep model=ip1,bp H=0.02,...``): the crest height
at x = 2.0 m (gauge_WH; % of H; the target: within 5 %, aim 3 %), the celerity between 2.0 m
and ``--gauge-b`` against sqrt(g(h + H)) (target: within 3 %), the RMS of eta(t) at 2.0 m against
H sech^2(k(x - ct - x0)) aligned by its crest (/ H), the trailing-tail amplitude, the mass check
(fluid particles all active, none behind the paddle or below the floor), each on the highest-particle
and the volume gauges. With gauges every ``--gauge-step`` m from ``--gauge-from`` to ``--gauge-b``:
the celerity fitted to every gauge's arrival (with its standard error), the crest at every gauge and
its decay along the flume (% of H per m), and the ideal-fluid reference (``--reference serre``, the
fully nonlinear Serre equations, or Peregrine's Boussinesq equations, ``jaxmps.analysis.boussinesq``)
driven by the run's own paddle record: what the paddle and the estimators do without the scheme's
errors.

    python benchmarks/validation/solitary_wave.py --sweep model=ip1,bp
    python benchmarks/validation/solitary_wave.py --set dx=0.01 flume_length=6.0 --preset corrected \
        --sweep model=ip1 H=0.05 --gauge-b 4.0 --tag rayrg25_0.05     # the recommended setting
    python benchmarks/validation/solitary_wave.py --set dx=0.01 paddle_law=goring --sweep model=ip1
    python benchmarks/validation/solitary_wave.py --sweep model=ip1 H=0.035 t0_scale=1.11,1.0 --stroke rayleigh \
        --gauge-from 0.25 --set flume_length=6.0     # the stroke law's pulse forming, against Serre
    python benchmarks/validation/solitary_wave.py --ensemble benchmarks/results/solitary_wave_rayrg25_*.json

``--set`` takes any ``solitary_wave`` key (defaults dx=0.02 flume_length=4.0 paddle_law=rayleigh
h=0.2; ``jaxmps cases --keys solitary_wave``), ``--preset`` named settings such as ``corrected``
(grad_correction=1 p_art=10 re_grad=2.5; the results file records the keys, not the name). The
flume is shortened to 4.0 m by default (the two gauges need no more, and the end-wall reflection
reaches the 3 m gauge only after the wave has passed). ``--stroke [goring|rayleigh]`` runs the
study's half-cosine ``stroke`` law instead, A = Goring's stroke S (``cases.flume.default_stroke``) or
the rayleigh law's 2H/(kh), at t0 = Goring's T and the matched t0, or at ``t0_scale`` x the matched
t0. ``--reanalyse``, ``--ensemble`` and ``--merge`` read saved results (no runs).

Runtime on the 2-core CPU: 34-92 s a run at dx 0.02 (6 m flume; about 10 min for the default ten
runs), 4-6 min a run at dx 0.01 in the 6 m flume, 18-31 min at dx 0.005 (measured 2026-12-24).

Writes ``benchmarks/results/solitary_wave_<tag>.json`` (after every run; default tag
``<law>_dx<dx>``), ``--ensemble ... --tag T`` ``benchmarks/results/solitary_wave_ensemble_<T>.json``,
and figures to ``benchmarks/results/figures/``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_preset, add_set, add_sweep, case_keys, commit, parse_sweep, write_json  # noqa: E402

HEIGHTS = (0.02, 0.035, 0.05, 0.06, 0.07)
DEFAULTS = {"dx": 0.02, "flume_length": 4.0, "paddle_law": "rayleigh", "h": 0.2}
SWEEP = {"model": ["ip1", "bp"], "H": list(HEIGHTS), "t0_scale": []}


def _gauge_metrics(t, a, b, x_b, H, h, flume, theory="boussinesq"):
    """:func:`jaxmps.analysis.waves.wave_metrics` of the traces ``a`` (x = 2.0 m) and ``b`` (x = x_b):
    crest and shape at 2.0 m against ``theory``'s wave, celerity between the two (b upstream of
    2.0 m when x_b < 2), and the tail up to :func:`jaxmps.analysis.waves.tail_window_end`."""
    from jaxmps.analysis import waves as fl

    tail_end = fl.tail_window_end(H, h, flume, theory=theory)
    if x_b > 2.0:
        return fl.wave_metrics(t, a, b, 2.0, x_b, H, h, tail_end=tail_end, theory=theory)
    m = fl.profile_metrics(t, a, H, h, tail_end=tail_end, theory=theory)
    mc = fl.wave_metrics(t, b, a, x_b, 2.0, H, h, theory=theory)
    m.update({k: mc[k] for k in ("celerity", "celerity_theory", "celerity_error")},
             crest_time_a=m["crest_time"], crest_b=mc["crest"])
    return m


def _extra_gauges(x_b, step=0.5, start=1.0):
    """Gauges every ``step`` m from ``start`` (m) to x_b, besides 2.0 m and x_b, for the
    multi-gauge celerity (none when x_b is upstream of 2.0 m or step is 0). Each gauge adds two
    probes to every step: seven gauges cost the 6 m flume at dx 0.01 about 5 % a step."""
    if x_b <= 2.0 or step <= 0:
        return ()
    return tuple(float(x) for x in np.arange(start, x_b + 1e-9, step)
                 if abs(x - 2.0) > 1e-9 and abs(x - x_b) > 1e-9)


def _crest_decay(t, traces, xs, H, h, theory="boussinesq"):
    """Crest and fitted height at every gauge relative to H (``crest_error`` and
    ``crest_fit_error`` of :func:`jaxmps.analysis.waves.profile_metrics`), the pulse's width
    (:func:`jaxmps.analysis.waves.pulse_width`, s), and the least-squares slope
    of each along the flume (fraction of H per metre; negative: the wave loses height as it
    runs). One slope over every gauge resolves a decay that the ~2 % scatter of a single
    gauge's crest hides."""
    from jaxmps.analysis import waves as fl

    m = [fl.profile_metrics(t, np.asarray(e), H, h, theory=theory) for e in traces]
    crest, fitted = [g["crest_error"] for g in m], [g["crest_fit_error"] for g in m]
    return {"crest_error": crest, "fit_error": fitted,
            "width": [fl.pulse_width(t, np.asarray(e)) for e in traces],
            "crest_per_m": float(np.polyfit(xs, crest, 1)[0]),
            "fit_per_m": float(np.polyfit(xs, fitted, 1)[0])}


def _multi_gauge(run, t, xp, x_b, more, H, h, flume, dx, t_end, theory="boussinesq",
                 reference="serre"):
    """The celerity from every gauge (:func:`jaxmps.analysis.waves.celerity_fit`, volume and highest-
    particle gauges) and the ideal-fluid reference driven by this run's own paddle record
    (:func:`jaxmps.analysis.boussinesq.flume`): its celerity over the same gauges, and each MPS gauge's
    arrival minus the reference's (ms), which separates what the paddle and the estimators do
    from what the scheme does."""
    from jaxmps.analysis import boussinesq
    from jaxmps.analysis import waves as fl

    if not more:
        return {}
    names = ["WH", "1"] + [str(i) for i in range(2, 2 + len(more))]
    xs = np.array([2.0, x_b, *more])
    order = np.argsort(xs)
    xs, names = xs[order], [names[i] for i in order]
    out = {"gauges_x": xs.tolist()}
    for key, probe in (("", "gauge"), ("vol_", "volume")):
        traces = [run.probes[f"{probe}_{n}"][1] for n in names]
        out[f"{key}celerity_fit"] = fl.celerity_fit(t, traces, xs, H, h, theory=theory)
        out[f"{key}crest_decay"] = _crest_decay(t, traces, xs, H, h, theory)
    ref = boussinesq.flume(t, xp, h, flume, xs, t_end=t_end, dx=min(dx, 0.01), equations=reference)
    rf = fl.celerity_fit(ref["t"], ref["eta"], xs, H, h, theory=theory)
    i2, ib = int(np.argmin(np.abs(xs - 2.0))), int(np.argmin(np.abs(xs - x_b)))
    rf["celerity_two_gauges"] = float((x_b - 2.0) / (rf["arrivals"][ib] - rf["arrivals"][i2]))
    rf["celerity_two_gauges_error"] = rf["celerity_two_gauges"] / rf["celerity_theory"] - 1
    rf["crest"] = [float(fl.crest(ref["t"], e, tau=None)["height"]) for e in ref["eta"]]
    rf["width"] = [fl.pulse_width(ref["t"], e) for e in ref["eta"]]
    rf["equations"] = reference
    out["reference"] = rf
    for key in ("", "vol_"):
        arr = np.asarray(out[f"{key}celerity_fit"]["arrivals"])
        out[f"{key}arrival_minus_reference_ms"] = (1000 * (arr - np.asarray(rf["arrivals"]))).tolist()
        out[f"{key}celerity_fit_vs_reference"] = (out[f"{key}celerity_fit"]["celerity"]
                                                  / rf["celerity"] - 1)
    return out


def one(model, H, dx, dt, flume, law="rayleigh", A=None, t0=None, h=0.2, x_b=3.0, extra=None,
        gauge_step=0.5, reference="serre", gauge_from=1.0):
    import jaxmps
    from jaxmps.analysis import waves as fl
    from jaxmps.core.constants import G
    from jaxmps.core.state import Kind
    from jaxmps.motion.paddles import SOLITARY_LAWS, solitary_constants

    more = _extra_gauges(x_b, gauge_step, gauge_from)
    kw = dict(dx=dx, model=model, H=H, h=h, flume_length=flume, gauges=(x_b,) + more,
              paddle_law=law, **(extra or {}))
    if dt:
        kw["dt"] = dt
    if A is not None:
        kw["A"] = A
    if t0 is not None:
        kw["t0"] = t0
    case = jaxmps.make_case("solitary_wave", **kw)
    h = case.settings["depth_built"]  # the theory's depth: h rounded to whole rows (hex lattice)
    theory = case.settings["wave_theory"]
    k, c = solitary_constants(H, h, G, theory)[:2]
    tau = 1.0 / (k * c)
    # until the crest has passed the far gauge and the tail behind it at 2.0 m has been seen,
    # but stop before the reflection from the end wall comes back to the 2.0 m gauge
    t_end = max(fl.crest_time(max(x_b, 2.0), H, h, theory=theory) + 2 * tau,
                fl.tail_window_end(H, h, flume, theory=theory))
    if law not in SOLITARY_LAWS:
        t_end = max(t_end, case.settings["stroke_t0"] + 3.0 / c + 4 * tau)
    t_wall = time.perf_counter()
    run = jaxmps.simulate(case, t_end=t_end, every=max(1, int(round(0.1 / case.dt))))
    wall = time.perf_counter() - t_wall
    t, e2 = run.probes["gauge_WH"]
    _, e3 = run.probes["gauge_1"]
    _, v2 = run.probes["volume_WH"]
    _, v3 = run.probes["volume_1"]
    _, xp = run.probes["paddle_x"]
    m = _gauge_metrics(t, e2, e3, x_b, H, h, flume, theory)
    # the same from the volume gauges (water volume over the gauge, blind to surface swelling)
    m.update({f"vol_{k}": v for k, v in _gauge_metrics(t, v2, v3, x_b, H, h, flume, theory).items()})
    m["x_b"] = x_b
    m.update(_multi_gauge(run, t, xp, x_b, more, H, h, flume, dx, t_end, theory, reference))
    s = run.state
    fluid = np.asarray(s.kind) == Kind.FLUID
    x = np.asarray(s.position)
    n0 = int(np.sum(np.asarray(case.state.active) & fluid))
    frames_x = run.frames["position"][:, fluid, 0] - run.frames["position"][:, case.settings["paddle_slots"][0], 0][:, None]
    m.update({
        "model": model, "H": H, "h": h, "dx": dx, "dt": case.dt, "flume_length": flume,
        "p_hat_weight": float(case.params.p_hat_weight),
        "law": law, "stroke_A": case.settings["stroke_A"], "stroke_t0": case.settings["stroke_t0"],
        "t_end": t_end, "steps": run.summary["steps"], "wall_s": wall,
        "ms_per_step": run.summary["ms_per_step"], "cg_iterations_mean": run.summary["cg_iterations_mean"],
        "particles": case.kind_counts(), "status": run.summary["status"],
        "fluid_start": n0, "fluid_end_active": int(np.sum(np.asarray(s.active) & fluid)),
        "min_gap_to_paddle_over_dx": float(frames_x.min() / dx),
        "min_fluid_z_over_dx": float(x[fluid, 1].min() / dx),
        "paddle_final": float(xp[-1]),
        "trace": {"t": t[::5].tolist(), "eta_2m": e2[::5].tolist(), "eta_b": e3[::5].tolist(),
                  "vol_2m": v2[::5].tolist(), "vol_b": v3[::5].tolist()},
    })
    # surface profile (highest fluid particle per 2 dx bin) at the frame nearest the crest's
    # passage at 2.0 m, and at the last frame: is the level behind the wave back at h?
    ft = run.frames["time"]
    for key, when in (("profile_crest", m["crest_time_a"]), ("profile_end", ft[-1])):
        f = int(np.argmin(np.abs(ft - when)))
        px, pz = run.frames["position"][f][fluid, 0], run.frames["position"][f][fluid, 1]
        edges = np.arange(0.0, flume + 1e-9, 2 * dx)
        b = np.digitize(px, edges)
        top = np.array([pz[b == i].max() if np.any(b == i) else np.nan for i in range(1, len(edges))])
        m[key] = {"time": float(ft[f]), "x": (0.5 * (edges[1:] + edges[:-1])).tolist(),
                  "eta": (top - case.settings["depth_built"]).tolist()}
    prof = m["profile_end"]
    xs, es = np.asarray(prof["x"]), np.asarray(prof["eta"])
    m["level_behind_end"] = float(np.nanmedian(es[(xs > 0.5) & (xs < 1.5)]))
    return m


def _figures(results, tag):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxmps.core.constants import G
    from jaxmps.motion.paddles import LAWS, SOLITARY_LAWS, solitary_constants

    out = os.path.join(RESULTS, "figures")
    os.makedirs(out, exist_ok=True)
    paths = []
    goring = [r for r in results if r["law"] in SOLITARY_LAWS]
    fig, ax = plt.subplots(figsize=(5, 4.5))
    for model, mk in (("bp", "s"), ("ip1", "o")):
        rr = [r for r in goring if r["model"] == model]
        if rr:
            ax.plot([r["H"] for r in rr], [r["crest"] for r in rr], mk, mfc="none",
                    label=f"{model.upper()} crest (0.05 s average)")
            if all("crest_fit" in r for r in rr):
                ax.plot([r["H"] for r in rr], [r["crest_fit"] for r in rr], mk,
                        label=f"{model.upper()} fitted solitary-wave height")
            if all("vol_crest_fit" in r for r in rr):
                ax.plot([r["H"] for r in rr], [r["vol_crest_fit"] for r in rr], mk, ms=9,
                        mfc="none", mew=1.5, label=f"{model.upper()} fitted, volume gauge")
    hs = np.linspace(0, 0.08, 2)
    ax.plot(hs, hs, "k-", lw=0.8, label="target")
    ax.plot(hs, 1.05 * hs, "k:", lw=0.8, label="±5 %")
    ax.plot(hs, 0.95 * hs, "k:", lw=0.8)
    ax.set_xlabel("target H (m)")
    ax.set_ylabel("computed crest at x = 2.0 m (m)")
    ax.set_title(f"Fig. 4 analogue, dx = {results[0]['dx']}")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    p = os.path.join(out, f"fig4_{tag}.png")
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    for r in results:
        t, e = np.asarray(r["trace"]["t"]), np.asarray(r["trace"]["eta_2m"])
        k, c, _, _ = solitary_constants(r["H"], r["h"], G, LAWS[r["law"]].theory)
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, e, lw=0.8, label=f"{r['model'].upper()} gauge x = 2.0 m (highest particle)")
        if "vol_2m" in r["trace"]:
            ax.plot(t, r["trace"]["vol_2m"], lw=1.2, label="volume gauge x = 2.0 m")
        ax.plot(t, r["H"] / np.cosh(k * c * (t - r["crest_time_a"])) ** 2, "k--", lw=1,
                label="H sech²(k(x − ct − x0))")
        fit = f", fitted {r['crest_fit']:.4f} m" if "crest_fit" in r else ""
        ax.set_title(f"{r['law']} H = {r['H']} m, dx = {r['dx']}, dt = {r['dt']:g} s: crest "
                     f"{r['crest']:.4f} m ({100 * r['crest_error']:+.1f} %){fit}, RMS "
                     f"{1000 * r['rms']:.2f} mm", fontsize=8)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("η (m)")
        ax.legend()
        ax.grid(alpha=0.3)
        p = os.path.join(out, f"eta_{tag}_{r['law']}_{r['model']}_H{r['H']}.png")
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def reanalyse(path):
    """Metrics of a results file recomputed from its stored traces (every 5th sample)."""
    from jaxmps.motion.paddles import LAWS

    with open(path) as f:
        data = json.load(f)
    for r in data["results"]:
        t = np.asarray(r["trace"]["t"])
        a = np.asarray(r["trace"]["eta_2m"])
        b = np.asarray(r["trace"].get("eta_b", r["trace"].get("eta_3m")))
        x_b = r.get("x_b", 3.0)
        th = LAWS[r["law"]].theory
        r.update(_gauge_metrics(t, a, b, x_b, r["H"], r["h"], r["flume_length"], th))
        if "vol_2m" in r["trace"]:
            va, vb = (np.asarray(r["trace"][k]) for k in ("vol_2m", "vol_b"))
            r.update({f"vol_{k}": v for k, v in _gauge_metrics(t, va, vb, x_b, r["H"], r["h"],
                                                                 r["flume_length"], th).items()})
        print(f"{r['law']} {r['model']} H={r['H']} dx={r['dx']}: crest {r['crest']:.4f} "
              f"({100 * r['crest_error']:+.1f} %), fitted {r['crest_fit']:.4f} "
              f"({100 * r['crest_fit_error']:+.1f} %), at {x_b} m {r['crest_b']:.4f}; celerity "
              f"{100 * r['celerity_error']:+.1f} %; RMS/H {r['rms_over_H']:.3f}; tail/H "
              f"{r['tail_over_H']:.3f}; level behind {r.get('level_behind_end', float('nan')):+.4f} m"
              + (f"; volume gauge: crest {100 * r['vol_crest_error']:+.1f} %, fitted "
                 f"{100 * r['vol_crest_fit_error']:+.1f} %, celerity {100 * r['vol_celerity_error']:+.1f} %"
                 if "vol_crest" in r else ""))
    data["meta"]["reanalysed"] = True
    with open(path, "w") as f:
        json.dump(data, f, indent=1)
    tag = os.path.splitext(os.path.basename(path))[0].replace("solitary_wave_", "")
    for p in _figures(data["results"], tag):
        print("figure", p)


def ensemble(paths, gauge="vol"):
    """Several realisations of the same runs (e.g. Δt 0.99e-3 / 1e-3 / 1.01e-3 s), read together.

    For each run setting (model, law, H, dx, flume, gauge, θ, stroke, the files' ``--set`` keys)
    found in more than one file: every run's crest / fitted / celerity, their
    mean and sample standard deviation, and the same readings of the mean trace (each run's gauge
    records interpolated onto a common 5 ms grid and averaged: the still-water noise, chaotic and
    uncorrelated between realisations, falls as 1/sqrt(runs), the wave does not). Also the
    fitted arrival time at each gauge against the theory's (:func:`jaxmps.analysis.waves.crest_time`):
    whether a celerity error comes from the generation (early or late at 2 m already) or from the
    propagation between the gauges. ``gauge``: "vol" (volume gauges) or "eta" (highest particle).
    Files written with extra gauges (``--gauge-step``) also give each run's least-squares celerity
    over all its gauges (:func:`jaxmps.analysis.waves.celerity_fit`, stored by the run), its standard error
    and the ideal-fluid reference's over the same gauges; nan for files without them.
    """
    from jaxmps.analysis import waves as fl
    from jaxmps.motion.paddles import LAWS, SOLITARY_LAWS

    keys = ("vol_2m", "vol_b") if gauge == "vol" else ("eta_2m", "eta_b")
    groups = {}
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        extra = tuple(sorted(data.get("meta", {}).get("set", {}).items()))  # the --set keys
        for r in data["results"]:
            key = (r["model"], r["law"], r["H"], r["dx"], r["flume_length"], r.get("x_b", 3.0),
                   r.get("p_hat_weight"), round(r.get("stroke_A", 0.0), 9),
                   round(r.get("stroke_t0", 0.0), 9), extra)
            groups.setdefault(key, []).append((os.path.basename(path), r))
    out = []
    for (model, law, H, dx, flume, x_b, *_), runs in sorted(groups.items(), key=lambda kv: str(kv[0])):
        if len({name for name, _ in runs}) < 2:  # realisations come from different files
            continue
        h = runs[0][1]["h"]
        t_end = min(r["trace"]["t"][-1] for _, r in runs)
        grid = np.arange(0.0, t_end, 0.005)
        rows, mean_a, mean_b = [], [], []
        for name, r in runs:
            t = np.asarray(r["trace"]["t"])
            a, b = (np.interp(grid, t, np.asarray(r["trace"][k])) for k in keys)
            th = LAWS[law].theory
            m = _gauge_metrics(grid, a, b, x_b, H, h, flume, th)
            lag = []  # against the paddle's analytic crest time (nan for the stroke laws)
            for e, x in ((a, 2.0), (b, x_b)):
                peak = grid[int(np.argmax(fl.smooth(grid, e, 0.05)))]
                lag.append(fl.fit_height(grid, e, H, h, peak, theory=th)["time"]
                           - fl.crest_time(x, H, h, theory=th)
                           if law in SOLITARY_LAWS else float("nan"))
            multi = r.get("vol_celerity_fit" if gauge == "vol" else "celerity_fit", {})
            nan = float("nan")
            rows.append({"file": name, "dt": r["dt"], "crest_error": m["crest_error"],
                         "fit_error": m["crest_fit_error"], "celerity_error": m["celerity_error"],
                         "lag_a_ms": 1e3 * lag[0], "lag_b_ms": 1e3 * lag[1],
                         "gauges": len(r.get("gauges_x", [])) or 2,
                         "celerity_fit_error": multi.get("celerity_error", nan),
                         "celerity_fit_se": multi.get("celerity_se", nan) / multi.get("celerity_theory", nan)
                         if multi else nan,
                         "reference_error": r.get("reference", {}).get("celerity_error", nan),
                         "noise_ahead_mm": 1e3 * m["noise_ahead"], "noise_crest_mm": 1e3 * m["noise_crest"]})
            mean_a.append(a)
            mean_b.append(b)
        mm = _gauge_metrics(grid, np.mean(mean_a, 0), np.mean(mean_b, 0), x_b, H, h, flume,
                            LAWS[law].theory)
        stat = {k: (float(np.mean([r[k] for r in rows])), float(np.std([r[k] for r in rows], ddof=1)))
                for k in ("crest_error", "fit_error", "celerity_error", "lag_a_ms", "lag_b_ms",
                          "celerity_fit_error", "reference_error", "noise_ahead_mm", "noise_crest_mm")}
        out.append({"model": model, "law": law, "H": H, "dx": dx, "flume_length": flume, "x_b": x_b,
                    "gauge": gauge, "runs": rows, "mean_sd": stat,
                    "mean_trace": {"crest_error": mm["crest_error"], "fit_error": mm["crest_fit_error"],
                                   "celerity_error": mm["celerity_error"]}})
        print(f"{model} H={H} dx={dx} flume {flume:g} m, {len(rows)} runs ({gauge} gauges): "
              f"crest / fitted / celerity 2 -> {x_b:g} m (%), fitted arrival - theory at 2 m and "
              f"{x_b:g} m (ms), celerity over all gauges ± se and the reference's (%)")
        for r in rows:
            print(f"  {r['file']:<45} dt {r['dt']:.5f}: {100 * r['crest_error']:+5.1f} / "
                  f"{100 * r['fit_error']:+5.1f} / {100 * r['celerity_error']:+5.1f}   "
                  f"{r['lag_a_ms']:+6.1f} {r['lag_b_ms']:+6.1f}   {r['gauges']} gauges "
                  f"{100 * r['celerity_fit_error']:+5.1f} ± {100 * r['celerity_fit_se']:.1f}, "
                  f"reference {100 * r['reference_error']:+5.1f}   noise ahead / across the crest "
                  f"{r['noise_ahead_mm']:.2f} / {r['noise_crest_mm']:.2f} mm")
        print("  mean ± sd of the runs"
              + "".join(f"  {k} {'+' if s[0] >= 0 else ''}{_shown(k, s[0])} ± {_shown(k, s[1])}"
                        for k, s in stat.items()))
        print(f"  the mean trace: {100 * mm['crest_error']:+.1f} / {100 * mm['crest_fit_error']:+.1f} / "
              f"{100 * mm['celerity_error']:+.1f} %")
    return out


def _shown(k, v):
    """A mean or sd of the ensemble: fractions in % and times in ms (0.1), lengths in mm (0.01)."""
    scale, digits = (1, 2) if k.endswith("_mm") else (1, 1) if k.endswith("_ms") else (100, 1)
    return f"{v * scale:.{digits}f}"


def _print_crests(r, H):
    """The volume crest at every gauge against the ideal-fluid reference's, % of H (runs with
    extra gauges)."""
    if "reference" not in r:
        return
    dec = r["vol_crest_decay"]
    print(f"  volume crest at the gauges {' '.join(f'{x:g}' for x in r['gauges_x'])} m (%): "
          + " ".join(f"{100 * v:+.1f}" for v in dec["crest_error"])
          + f"; decay {100 * dec['crest_per_m']:+.2f} % of H per m (fitted "
          f"{100 * dec['fit_per_m']:+.2f}); the reference's crests (%): "
          + " ".join(f"{100 * (v / H - 1):+.1f}" for v in r["reference"]["crest"]), flush=True)
    print("  pulse width (FWHM, s) at the gauges: volume "
          + " ".join(f"{v:.3f}" for v in dec["width"]) + "; the reference "
          + " ".join(f"{v:.3f}" for v in r["reference"]["width"]), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_set(ap, DEFAULTS, "solitary_wave keys, e.g. p_hat_weight=0 (the plain pressure gradient)")
    add_preset(ap)
    add_sweep(ap, SWEEP)
    ap.add_argument("--gauge-b", type=float, default=3.0,
                    help="second gauge for the celerity (below 2.0: upstream of gauge_WH, for short flumes)")
    ap.add_argument("--gauge-step", type=float, default=0.5,
                    help="extra gauges every this many m from --gauge-from to --gauge-b for the multi-gauge "
                         "celerity and the ideal-fluid reference (0: only 2.0 m and --gauge-b)")
    ap.add_argument("--gauge-from", type=float, default=1.0,
                    help="first of the extra gauges, m from the paddle (e.g. 0.25 to see the wave form)")
    ap.add_argument("--reference", default="serre", choices=("serre", "peregrine"),
                    help="equations of the ideal-fluid reference driven by the paddle record")
    ap.add_argument("--stroke", nargs="?", const="goring", default=None, choices=("goring", "rayleigh"),
                    help="the stroke law instead of paddle_law: A = Goring's stroke S (goring, the default: "
                         "cases.flume.default_stroke) or the rayleigh law's 2H/(kh) with Rayleigh's k, "
                         "at t0 = Goring's T and the matched t0 (peak speed pi A/(2 t0) = c H/(h + H)), "
                         "or at each --sweep t0_scale=F x the matched t0")
    ap.add_argument("--tag", default=None, help="results file tag")
    ap.add_argument("--reanalyse", metavar="JSON",
                    help="recompute the metrics and figures from the traces stored in JSON (no runs)")
    ap.add_argument("--ensemble", nargs="+", metavar="JSON",
                    help="read realisations of the same runs together: per-run scatter, the mean "
                         "trace's readings, arrival times against theory (no runs)")
    ap.add_argument("--merge", nargs="+", metavar="JSON",
                    help="one Fig. 4 from several results files (e.g. BP and IP1 run apart), "
                         "written as fig4_<tag>.png (no runs)")
    args = ap.parse_args(argv)
    if args.reanalyse:
        return reanalyse(args.reanalyse)
    keys = case_keys(args, DEFAULTS, "solitary_wave")
    sweep_defaults = dict(SWEEP)
    for k in ("model", "H"):  # a single value given with --set
        if k in keys:
            sweep_defaults[k] = [keys.pop(k)]
    sweep = parse_sweep(args.sweep, sweep_defaults, allowed=SWEEP)
    if sweep["t0_scale"] and not args.stroke:
        ap.error("--sweep t0_scale needs --stroke")
    if "gauges" in keys:
        ap.error("the gauges are --gauge-b, --gauge-step and --gauge-from")
    if args.ensemble:
        out = ensemble(args.ensemble)
        if args.tag:
            write_json(os.path.join(RESULTS, f"solitary_wave_ensemble_{args.tag}.json"), out)
        return None
    if args.merge:
        results = []
        for path in args.merge:
            with open(path) as f:
                results += json.load(f)["results"]
        print("figure", _figures(results, args.tag or "merged")[0])
        return None
    import jax
    jax.config.update("jax_enable_x64", True)
    from jaxmps.cases.flume import default_stroke
    from jaxmps.core.constants import G
    from jaxmps.motion.paddles import solitary_constants

    # the keys every results row records apart; the rest ("set" in the file's meta) as the old --set
    dx, flume, law, h = (keys.pop(k) for k in ("dx", "flume_length", "paddle_law", "h"))
    dx, flume, h = float(dx), float(flume), float(h)
    dt = keys.pop("dt", None)
    extra = keys
    results = []
    tag = args.tag or f"{'stroke' if args.stroke else law}_dx{dx}"
    meta = {"jax": jax.__version__, "device": str(jax.devices()[0]), "machine": platform.machine(),
            "commit": commit(), "dtype": "float64", "flume_length": flume, "set": extra}
    path = os.path.join(RESULTS, f"solitary_wave_{tag}.json")

    def save():
        """Written after every run, so that a stopped sweep keeps the heights it finished."""
        os.makedirs(RESULTS, exist_ok=True)
        with open(path, "w") as f:
            json.dump({"meta": meta, "results": results}, f, indent=1)
        return path

    if args.stroke:
        for model in sweep["model"]:
            for H in sweep["H"]:
                _, _, S, T = solitary_constants(H, h, G)
                A = S if args.stroke == "goring" else solitary_constants(H, h, G, "rayleigh")[2]
                # the t0 that matches the peak speed pi A / (2 t0) to c H / (h + H) for this A
                matched = default_stroke(H, h, G)[1] * A / S
                t0s = (matched, T)
                if sweep["t0_scale"]:
                    t0s = [f * matched for f in sweep["t0_scale"]]
                for t0 in t0s:
                    results.append(one(model, H, dx, dt, flume, "stroke", A, t0, h=h,
                                       x_b=args.gauge_b, extra=extra, gauge_step=args.gauge_step,
                                       reference=args.reference, gauge_from=args.gauge_from))
                    save()
                    r = results[-1]
                    print(f"stroke {model} H={H} A={r['stroke_A']:.4f} t0={r['stroke_t0']:.3f}: "
                          f"crest {r['crest']:.4f} ({100 * r['crest_error']:+.1f} %) tail {r['tail']:.4f} | "
                          f"volume gauge: crest {100 * r['vol_crest_error']:+.1f} % fitted "
                          f"{100 * r['vol_crest_fit_error']:+.1f} % tail/H {r['vol_tail_over_H']:.2f}",
                          flush=True)
                    _print_crests(r, H)
    else:
        for model in sweep["model"]:
            for H in sweep["H"]:
                r = one(model, H, dx, dt, flume, law, h=h, x_b=args.gauge_b,
                        extra=extra, gauge_step=args.gauge_step, reference=args.reference,
                        gauge_from=args.gauge_from)
                results.append(r)
                save()
                print(f"{model} H={H} dx={dx}: crest {r['crest']:.4f} ({100 * r['crest_error']:+.1f} %) "
                      f"fitted {r['crest_fit']:.4f} ({100 * r['crest_fit_error']:+.1f} %) "
                      f"celerity {r['celerity']:.3f} vs {r['celerity_theory']:.3f} "
                      f"({100 * r['celerity_error']:+.1f} %) RMS/H {r['rms_over_H']:.3f} "
                      f"tail/H {r['tail_over_H']:.3f} | volume gauge: crest {100 * r['vol_crest_error']:+.1f} % "
                      f"fitted {100 * r['vol_crest_fit_error']:+.1f} % celerity "
                      f"{100 * r['vol_celerity_error']:+.1f} % | fluid {r['fluid_start']}->{r['fluid_end_active']} "
                      f"gap {r['min_gap_to_paddle_over_dx']:.2f} dx  {r['ms_per_step']:.0f} ms/step "
                      f"{r['wall_s']:.0f} s", flush=True)
                if "reference" in r:
                    print(f"  celerity over the {len(r['gauges_x'])} gauges {r['gauges_x'][0]:g}-"
                          f"{r['gauges_x'][-1]:g} m: volume {100 * r['vol_celerity_fit']['celerity_error']:+.1f}"
                          f" +- {100 * r['vol_celerity_fit']['celerity_se'] / r['celerity_theory']:.1f} %, "
                          f"highest particle {100 * r['celerity_fit']['celerity_error']:+.1f} %; the "
                          f"ideal-fluid reference ({r['reference']['equations']}) "
                          f"{100 * r['reference']['celerity_error']:+.1f} % "
                          f"(two gauges {100 * r['reference']['celerity_two_gauges_error']:+.1f} %); "
                          f"volume arrival - reference (ms): "
                          + " ".join(f"{v:+.0f}" for v in r["vol_arrival_minus_reference_ms"]), flush=True)
                    _print_crests(r, H)
    print("wrote", save())
    for p in _figures(results, tag):
        print("figure", p)


if __name__ == "__main__":
    main()
