"""The study's pressure-oscillation comparison (its Fig. 1-2), BP vs IP1 vs IP2, and the same
models against real wall-pressure data (Lobovsky et al. 2014, Buchner 2002).

Measures, per model (BP, IP1, IP2):
- ``dam_break``: the study's dam break (1 s, wall probe at z = 0.02 m): roughness (Pa; the std of p
  minus its 0.05 s moving average, t >= 0.25 s and on the plateau t >= 0.5 s) and its ratio to BP's
  (the target: <= 1/3), peak (Pa), interior particles misflagged as surface, the share of
  negative fluid pressures, CG iterations and ms per step;
- ``hydrostatic``: the tank at rest (dx 0.02, 2 s): bottom pressure mean and std over rho g H
  (targets: mean within 3 %, std <= 2 %);
- ``lobovsky``, ``buchner``: wall-pressure sensors against the measured traces (Lobovsky et al. 2014
  H = 300 mm sensors 1, 3, 4; Buchner 2002 P1), on p* = p/(rho g H) over t* = t sqrt(g/H): arrival,
  first peak, plateau and plateau noise (p*) of model and data, and the rms p* error over t* >= 2;
- ``grid``: roughness and the Lobovsky sensor-1 error over IP1's a0 and IP2's gamma (vmapped ensembles).

    python benchmarks/validation/pressure_oscillation.py                           # dx 0.01, the study
    python benchmarks/validation/pressure_oscillation.py --set dx=0.02 --quick      # CI-size
    python benchmarks/validation/pressure_oscillation.py --set dx=0.02 dam_break.dt=5e-4 --parts dam_break hydrostatic \
        --improve shift=0.2 surface_spread=0.2 surface_scan=2.1 a0=0.024 a1=0.5 a2=0.5

Keys: ``--set KEY=VALUE`` goes to every part's runs, ``PART.KEY=VALUE`` to one part (the script's
own per-part defaults, ``hydrostatic.dx=0.02 buchner.dx=0.02 buchner.dt=5e-4 grid.dx=0.02``, hold
unless set that way; default dx=0.01; the old ``--dt`` is ``dam_break.dt``). ``--improve
KEY=VALUE`` keys go to the IP1 and IP2 runs only (e.g. ``shift=0.2``): BP stays the study's baseline
that the roughness ratios are taken against.

Runtime on the 2-core CPU: about 20 min at dx 0.01 (every part); a few minutes with ``--set dx=0.02
--quick`` (estimate).

Writes ``benchmarks/results/pressure_oscillation/pressure_oscillation.json`` (every number of the
tables; ``--out`` sets the folder) and the figures fig1_snapshots.png, fig2_wall_pressure.png,
hydrostatic.png, lobovsky.png, buchner.png, coefficient_grid.png beside it. The tables are printed as
Markdown.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
import jaxmps.data  # noqa: E402
from jaxmps.analysis import signals  # noqa: E402
from jaxmps.calibration import load_reference  # noqa: E402
from jaxmps.core.constants import G  # noqa: E402
from jaxmps.core.state import Kind, Surface  # noqa: E402
from jaxmps.run.ensemble import ensemble, grid  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, parse_set, scoped, write_json  # noqa: E402

MODELS = ("bp", "ip1", "ip2")
RHO = 1000.0


#: case keys applied to the IP1 and IP2 runs only (``--improve``, e.g. shift=0.2): BP stays the
#: study's baseline that roughness ratios are taken against
IMPROVED_SET: dict = {}
PARTS = ("dam_break", "hydrostatic", "lobovsky", "buchner", "grid")
#: plain keys go to every part, PART.KEY to one; the per-part ones hold unless set as PART.KEY
DEFAULTS = {"dx": 0.01, "hydrostatic.dx": 0.02, "buchner.dx": 0.02, "buchner.dt": 5e-4,
            "grid.dx": 0.02}


def make(name, model, **kw):
    """``jaxmps.make_case`` with ``IMPROVED_SET`` for IP1 and IP2."""
    extra = IMPROVED_SET if model in ("ip1", "ip2") else {}
    return jaxmps.make_case(name, model=model, **{**kw, **extra})


def _ref(name: str) -> str:
    return jaxmps.data.path(name)


def study_dam_break(kw, t_end, every):
    """Dam break of the study: snapshots, the z = 0.02 m wall probe, the table's numbers."""
    rows, runs = {}, {}
    dx = float(kw["dx"])
    for m in MODELS:
        case = make("dam_break", m, **kw)
        t0 = time.perf_counter()
        failed = None
        try:
            run = jaxmps.simulate(case, t_end=t_end, every=every, keep_frames=True)
        except jaxmps.SimulationError as e:  # compare up to the failing step, say so
            run, failed = e.run, e.time
            print(f"  dam break {m}: {e}", flush=True)
        wall = time.perf_counter() - t0
        t, p = run.probes["wall_pressure"]
        fr = run.frames
        flagged = misflag = 0
        neg = tot = 0
        for k in range(len(fr["time"])):
            fluid = fr["active"][k] & (run.kind == Kind.FLUID)
            flagged += int(np.sum(fluid & (fr["surface"][k] == Surface.SURFACE)))
            misflag += signals.misflagged_surface(fr["position"][k], run.kind, fr["active"][k],
                                                   fr["surface"][k], dx)
            neg += int(np.sum(fr["pressure"][k][fluid] < 0))
            tot += int(np.sum(fluid))
        rows[m] = {
            "roughness_impact_plateau_Pa": signals.roughness(t, p, 0.25, min(t_end, t[-1]), 0.05),
            "roughness_plateau_Pa": (signals.roughness(t, p, 0.5, t_end, 0.05)
                                     if t[-1] > 0.6 else float("nan")),
            "peak_Pa": float(np.max(p)),
            "misflagged_interior": misflag, "flagged_surface": flagged,
            "frames": len(fr["time"]),
            "negative_pressure_share": neg / max(tot, 1),
            "cg_iterations_mean": float(np.mean(run.diagnostics["cg_iterations"])),
            "ms_per_step": run.summary["ms_per_step"], "wall_s": wall,
            "particles": sum(run.summary["particles"].values()),
            "failed_at_s": failed, "dt": case.dt,
        }
        runs[m] = run
        print(f"  dam break {m}: {rows[m]['roughness_impact_plateau_Pa']:.0f} Pa roughness, "
              f"{rows[m]['ms_per_step']:.1f} ms/step", flush=True)
    bp = rows["bp"]["roughness_impact_plateau_Pa"]
    for m in MODELS:
        rows[m]["roughness_vs_bp"] = rows[m]["roughness_impact_plateau_Pa"] / bp
        rows[m]["cost_vs_bp"] = rows[m]["ms_per_step"] / rows["bp"]["ms_per_step"]
    return rows, runs


def hydrostatic(kw, t_end):
    rows = {}
    dx = float(kw["dx"])
    for m in MODELS:
        case = make("hydrostatic", m, **kw)
        run = jaxmps.simulate(case, t_end=t_end, every=10**6)
        t, p = run.probes["bottom_pressure"]
        sel = t >= t_end / 2
        h = case.settings["depth"]
        rows[m] = {"mean_over_rho_g_H": float(np.mean(p[sel]) / (RHO * G * h)),
                   "mean_over_rho_g_(H+l0/2)": float(np.mean(p[sel]) / (RHO * G * (h + dx / 2))),
                   "std_over_rho_g_H": float(np.std(p[sel]) / (RHO * G * h)),
                   "t": t, "p": p, "H": h}
        print(f"  hydrostatic {m}: mean {rows[m]['mean_over_rho_g_H']:.4f} rho g H, "
              f"std {100 * rows[m]['std_over_rho_g_H']:.1f} %", flush=True)
    return rows


#: sensors compared: (probe, reference file, plateau window in t*)
LOBOVSKY = [("wall_pressure_1", "lobovsky_2014_h300_p1.csv"),
            ("wall_pressure_3", "lobovsky_2014_h300_p3.csv"),
            ("wall_pressure_4", "lobovsky_2014_h300_p4.csv")]
BUCHNER = [("wall_pressure_1", "buchner_2002_pressure_p1_trixi.csv")]
FEATURES = dict(threshold=0.1, peak_window=0.6, plateau=(4.0, 5.5), noise_window=0.2)


def experiment(preset, sensors, kw, t_star_end, models=MODELS, params=None):
    """Run a preset with each model; features of model and data on t*, p* axes. A run that
    fails numerically is compared up to the failing step and marked ``failed_at_t_star``."""
    rows, traces = {}, {}
    for m in models:
        case = make("dam_break", m, preset=preset, **kw)
        H = case.settings["column_height"]
        ts = math.sqrt(H / G)
        failed = None
        try:
            run = jaxmps.simulate(case, t_end=t_star_end * ts, every=10**6,
                                  params=None if params is None else case.params.replace(**params))
        except jaxmps.SimulationError as e:
            run, failed = e.run, e.time / ts
            print(f"  {preset} {m}: {e}", flush=True)
        rows[m], traces[m] = {"failed_at_t_star": failed}, {}
        for probe, fname in sensors:
            t, p = run.probes[probe]
            ref = load_reference(_ref(fname), H=H)
            fm = signals.trace_features(t / ts, p / (RHO * G * H), **FEATURES)
            fr = signals.trace_features(ref.time / ts, ref.value / (RHO * G * H), **FEATURES)
            # error of the 0.05 t*-smoothed trace against the data over t* in [2, end]
            tt = ref.time / ts
            sel = (tt >= 2.0) & (tt <= min(t_star_end, t[-1] / ts))
            ps = signals.moving_average(t / ts, p / (RHO * G * H), 0.05)
            rms = float(np.sqrt(np.mean((np.interp(tt[sel], t / ts, ps)
                                         - ref.value[sel] / (RHO * G * H)) ** 2)))
            rows[m][probe] = {"model": fm, "data": fr, "rms_p_star": rms, "file": fname,
                              "arrival_error_t_star": fm["arrival"] - fr["arrival"],
                              "peak_ratio": fm["peak"] / fr["peak"],
                              "plateau_ratio": fm["plateau"] / fr["plateau"]}
            traces[m][probe] = (t / ts, p / (RHO * G * H), tt, ref.value / (RHO * G * H))
        print(f"  {preset} {m}: rms p* " + ", ".join(
            f"{k} {v['rms_p_star']:.3f}" for k, v in rows[m].items() if isinstance(v, dict)),
            flush=True)
    return rows, traces


def coefficient_grid(kw, t_end, n_lob):
    """Roughness of the study's dam break and the Lobovsky error over a0 (IP1) and gamma (IP2),
    each as one vmapped ensemble."""
    out = {}
    for model, name, values in (("ip1", "a0", [0.03, 0.096, 0.3]),
                                ("ip2", "gamma", [0.003, 0.01, 0.03])):
        case = make("dam_break", model, **kw)
        n = int(round(t_end / case.dt))
        batch, coords = grid(case.params, **{name: values})
        tr = ensemble(case, batch, n)
        t = case.dt * np.arange(1, n + 1)  # a failed member's own clock stops: use the grid
        ok = [int(np.asarray(tr["status"][k])[-1]) == 0 for k in range(len(values))]
        rough = [signals.roughness(t, np.asarray(tr["wall_pressure"][k]), 0.25, t_end)
                 if ok[k] else float("nan") for k in range(len(values))]
        lob = make("dam_break", model, preset="lobovsky_h300", **kw)
        H = lob.settings["column_height"]
        ts = math.sqrt(H / G)
        m = int(round(n_lob * ts / lob.dt))
        batch, _ = grid(lob.params, **{name: values})
        trl = ensemble(lob, batch, m)
        ref = load_reference(_ref(LOBOVSKY[0][1]), H=H)
        tt = ref.time / ts
        sel = (tt >= 2.0) & (tt <= n_lob)
        tl = lob.dt * np.arange(1, m + 1) / ts
        errs = []
        for k in range(len(values)):
            if int(np.asarray(trl["status"][k])[-1]) != 0:
                errs.append(float("nan"))
                continue
            ps = signals.moving_average(tl, np.asarray(trl["wall_pressure_1"][k]) / (RHO * G * H), 0.05)
            errs.append(float(np.sqrt(np.mean((np.interp(tt[sel], tl, ps)
                                               - ref.value[sel] / (RHO * G * H)) ** 2))))
        out[model] = {"name": name, "values": values, "roughness_Pa": rough,
                      "lobovsky_p1_rms_p_star": errs, "ok": ok}
        print(f"  grid {model} {name}: roughness {np.round(rough, 0)}  Lobovsky p1 rms "
              f"{np.round(errs, 3)}", flush=True)
    return out


def figures(out, study_runs, hydro, lob_traces, buch_traces, grid_rows, dx):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxmps.plots import snapshot

    paths = []
    if study_runs:
        paths += _study_figures(out, study_runs, dx, plt, snapshot)
    if hydro:
        paths.append(_hydrostatic_figure(out, hydro, plt))
    paths += _experiment_figures(out, lob_traces, buch_traces, dx, plt)
    if grid_rows:
        paths.append(_grid_figure(out, grid_rows, plt))
    return paths


def _study_figures(out, study_runs, dx, plt, snapshot):
    paths = []
    times = (0.2, 0.4, 0.6)
    fig, axes = plt.subplots(len(MODELS), len(times), figsize=(12, 10), squeeze=False)
    vmax = max(float(np.percentile(r.frames["pressure"][:, r.kind == Kind.FLUID], 99))
               for r in study_runs.values())
    for i, m in enumerate(MODELS):
        run = study_runs[m]
        for j, tq in enumerate(times):
            k = int(np.argmin(np.abs(run.frames["time"] - tq)))
            sc = snapshot(run, k, ax=axes[i, j], vmax=vmax)
            axes[i, j].set_title(f"{m.upper()}  t = {run.frames['time'][k]:.2f} s", fontsize=9)
            axes[i, j].set_aspect("equal")
    fig.colorbar(sc, ax=axes, shrink=0.6, label="p (Pa)")
    paths.append(os.path.join(out, "fig1_snapshots.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4))
    for m in MODELS:
        t, p = study_runs[m].probes["wall_pressure"]
        ax.plot(t, p, lw=0.7, label=m.upper())
    ax.set_xlabel("t (s)")
    ax.set_ylabel("p at the right wall, z = 0.02 m (Pa)")
    ax.set_title(f"dam break of the study, dx = {dx:g} m")
    ax.legend()
    paths.append(os.path.join(out, "fig2_wall_pressure.png"))
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _hydrostatic_figure(out, hydro, plt):
    fig, ax = plt.subplots(figsize=(8, 4))
    for m in MODELS:
        r = hydro[m]
        ax.plot(r["t"], r["p"] / (RHO * G * r["H"]), lw=0.7, label=m.upper())
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(0, 2)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("bottom pressure / rho g H")
    ax.legend()
    path = os.path.join(out, "hydrostatic.png")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _experiment_figures(out, lob_traces, buch_traces, dx, plt):
    paths = []
    for name, tr in (("lobovsky", lob_traces), ("buchner", buch_traces)):
        if not tr:
            continue
        probes = list(next(iter(tr.values())))
        fig, axes = plt.subplots(len(probes), 1, figsize=(8, 2.8 * len(probes)), squeeze=False)
        for i, pr in enumerate(probes):
            ax = axes[i, 0]
            for m in tr:
                tm, pm, tt, pd = tr[m][pr]
                ax.plot(tm, signals.moving_average(tm, pm, 0.05), lw=0.8, label=m.upper())
            ax.plot(tt, pd, "k.", ms=3, label="experiment")
            ax.set_ylabel(f"p*  {pr}")
            ax.set_xlim(1.5, tm[-1])
            ax.legend(fontsize=7)
        axes[-1, 0].set_xlabel("t* = t sqrt(g/H)")
        fig.suptitle(f"{name}: 2D MPS (dx = {dx:g} m, smoothed over 0.05 t*) vs 3D experiment")
        paths.append(os.path.join(out, f"{name}.png"))
        fig.tight_layout()
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def _grid_figure(out, grid_rows, plt):
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, (m, r) in zip(axes, grid_rows.items()):
        ax.plot(r["values"], r["roughness_Pa"], "o-", label="roughness (Pa)")
        ax2 = ax.twinx()
        ax2.plot(r["values"], r["lobovsky_p1_rms_p_star"], "s--", color="C1",
                 label="Lobovsky p1 rms (p*)")
        ax.set_xscale("log")
        ax.set_xlabel(f"{m.upper()} {r['name']}")
        ax.set_ylabel("roughness (Pa)")
        ax2.set_ylabel("rms error (p*)", color="C1")
    fig.tight_layout()
    path = os.path.join(out, "coefficient_grid.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def markdown(res) -> str:
    lines = ["| model | roughness (Pa) | × BP | misflagged interior | negative p share | CG it/step | ms/step | × BP |",
             "|---|---|---|---|---|---|---|---|"]
    for m, r in res["dam_break"].items():
        lines.append(f"| {m.upper()} | {r['roughness_impact_plateau_Pa']:.0f} | {r['roughness_vs_bp']:.2f} "
                     f"| {r['misflagged_interior']} of {r['flagged_surface']} | {100 * r['negative_pressure_share']:.2f} % "
                     f"| {r['cg_iterations_mean']:.0f} | {r['ms_per_step']:.1f} | {r['cost_vs_bp']:.2f} |")
    lines += ["", "| model | hydrostatic mean / rho g H | std / rho g H |", "|---|---|---|"]
    for m, r in res["hydrostatic"].items():
        lines.append(f"| {m.upper()} | {r['mean_over_rho_g_H']:.4f} | {100 * r['std_over_rho_g_H']:.1f} % |")
    for name in ("lobovsky", "buchner"):
        lines += ["", f"| {name} | sensor | arrival t* (model / data) | first peak p* | plateau p* | plateau noise p* | rms p* |",
                  "|---|---|---|---|---|---|---|"]
        for m, rows in res[name].items():
            for pr, r in rows.items():
                if not isinstance(r, dict):
                    continue
                a, b = r["model"], r["data"]
                lines.append(f"| {m.upper()} | {pr} | {a['arrival']:.2f} / {b['arrival']:.2f} | "
                             f"{a['peak']:.2f} / {b['peak']:.2f} | {a['plateau']:.2f} / {b['plateau']:.2f} | "
                             f"{a['noise']:.3f} / {b['noise']:.3f} | {r['rms_p_star']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "case keys of every part, PART.KEY=VALUE of one part")
    ap.add_argument("--improve", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                    help="case keys for the IP1 and IP2 runs only, e.g. shift=0.2 (particle "
                         "shifting); BP stays the study's baseline")
    ap.add_argument("--parts", nargs="*", default=list(PARTS), choices=PARTS,
                    help="which comparisons to run (default: all)")
    ap.add_argument("--t-end", type=float, default=1.0, help="study dam break, simulated s")
    ap.add_argument("--t-star", type=float, default=7.0, help="experiments, t* = t sqrt(g/H)")
    ap.add_argument("--quick", action="store_true", help="short times, no coefficient grid")
    ap.add_argument("--out", default=os.path.join(RESULTS, "pressure_oscillation"), help="results folder")
    a = ap.parse_args(argv)
    IMPROVED_SET.clear()
    IMPROVED_SET.update(parse_set(a.improve))
    user = parse_set(a.set)
    keys = {p: scoped({**DEFAULTS, **user}, p) for p in PARTS}
    parts = [p for p in a.parts if not (a.quick and p == "grid")]
    if a.quick:
        a.t_end, a.t_star = 0.6, 6.0
    os.makedirs(a.out, exist_ok=True)
    res = {"dx": keys["dam_break"]["dx"], "buchner_dx": keys["buchner"]["dx"], "t_end": a.t_end,
           "t_star": a.t_star, "jax": jax.__version__, "device": str(jax.devices()[0]),
           "improved_set": dict(IMPROVED_SET), "set": user,
           "dam_break": {}, "hydrostatic": {}, "lobovsky": {}, "buchner": {}, "grid": {}}
    dt = jaxmps.make_case("dam_break", **keys["dam_break"]).dt
    every = max(1, int(round(0.05 / dt)))
    study_runs, hydro, lob_tr, buch_tr = {}, {}, {}, {}
    if "dam_break" in parts:
        res["dam_break"], study_runs = study_dam_break(keys["dam_break"], a.t_end, every)
    if "hydrostatic" in parts:
        hydro = hydrostatic(keys["hydrostatic"], 2.0)
        res["hydrostatic"] = {m: {k: v for k, v in r.items() if k not in ("t", "p")}
                              for m, r in hydro.items()}
    if "lobovsky" in parts:
        res["lobovsky"], lob_tr = experiment("lobovsky_h300", LOBOVSKY, keys["lobovsky"], a.t_star)
    if "buchner" in parts:
        # Buchner's 0.6 m column: the run-up jet exceeds Courant 1 at dt = 1e-3 s and dx = 0.02
        res["buchner"], buch_tr = experiment("buchner_2002", BUCHNER, keys["buchner"], a.t_star)
    if "grid" in parts:
        res["grid"] = coefficient_grid(keys["grid"], a.t_end, a.t_star)
    paths = figures(a.out, study_runs, hydro, lob_tr, buch_tr, res["grid"], float(keys["dam_break"]["dx"]))
    write_json(os.path.join(a.out, "pressure_oscillation.json"), res, default=float)
    print(markdown(res))
    for p in paths:
        print("figure", p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
