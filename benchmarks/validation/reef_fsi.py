"""The study's Fig. 5-8: an elastic structure on the reef hit by solitary waves (``reef_fsi``).

Measures, for each pressure model (BP, IP1) and coupling (conservative, study) and each wave height
(the heights of one (model, coupling) run as one vmapped ensemble over the traced paddle height
``paddle_H``, one compilation): the highest-particle gauge's crest at 2 m (m, 0.05 s average; against
the target H), the peak fluid-side and received forces Fw and Fs (N/m; Fw = Fs for the conservative
coupling), the structure's tip deflection peak (m), the face pressure 0.02 m above the reef (Pa,
0.1 s average) at rest and at its peak, and the still-water noise (Fw sd over 1-2 s, N/m) that the
impact is read against. The study's figures are the reference.

    python benchmarks/validation/reef_fsi.py                       # dx 0.02, dt 2e-3 (BP 1e-3), 5.5 s, 5 heights
    python benchmarks/validation/reef_fsi.py --sweep coupling=study model=bp,ip1 --out benchmarks/results/reef_study
    python benchmarks/validation/reef_fsi.py --sweep model=ip1 coupling=conservative --preset corrected \
        --out benchmarks/results/reef_fsi_ray5_rg25
    python benchmarks/validation/reef_fsi.py --plot-only benchmarks/results/reef_fsi   # figures from saved npz

``--set KEY=VALUE`` passes any ``reef_fsi`` case key (``jaxmps cases --keys reef_fsi``) to every run
(defaults dx=0.02 dt=2e-3 solid_dx=0.005), ``MODEL.KEY=VALUE`` to one model's runs (default
``bp.dt=1e-3``: at 2e-3 BP's still-water noise breaks the run before the wave arrives, measured at
dx 0.02; it holds unless set as ``bp.dt``). The keys that differ from the defaults are stored in each
npz, and a saved result made with other keys is refused, not reused (``--force`` reruns it, or choose
another ``--out``). Partial results are saved after every (model, coupling) as
``<model>_<coupling>.npz``.

Runtime on the 2-core CPU: about 1 h for the default (per (model, coupling) and five heights: BP
17.5 min, IP1 10 min; measured 2026-12-24).

Writes ``benchmarks/results/reef_fsi/reef_fsi.json`` (``--out`` sets the folder) and the figures
``fig5_structure_pressure.png``, ``fig6_profiles.png``, ``fig7_forces.png``, ``fig8_shapes.png`` beside it.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_preset, add_set, add_sweep, case_keys, parse_sweep, scoped, write_json  # noqa: E402

HEIGHTS = (0.020, 0.035, 0.050, 0.060, 0.070)
#: window of still water at the structure, s: after the start, before the largest wave
#: (0.07 m) reaches it (its Fw rises from about 2.1 s at dx 0.02)
STILL = (1.0, 2.0)
DEFAULTS = {"dx": 0.02, "dt": 2e-3, "bp.dt": 1e-3, "solid_dx": 0.005}
SWEEP = {"model": ["bp", "ip1"], "coupling": ["conservative", "study"], "H": list(HEIGHTS)}


def run(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxmps
    from jaxmps.run.ensemble import ensemble, grid

    keys = case_keys(args, DEFAULTS, "reef_fsi")
    # recorded in each npz: the keys that differ from the script's defaults (as the old --set keys)
    extra = {k: v for k, v in keys.items() if DEFAULTS.get(k, object()) != v}
    sweep = parse_sweep(args.sweep, SWEEP, allowed=SWEEP)

    os.makedirs(args.out, exist_ok=True)
    heights = [float(h) for h in sweep["H"]]
    for model in sweep["model"]:
        kw = scoped(keys, model)
        dt = float(kw.pop("dt"))
        n_steps = int(round(args.t_end / dt))
        for coupling in sweep["coupling"]:
            path = os.path.join(args.out, f"{model}_{coupling}.npz")
            if os.path.exists(path) and not args.force:
                with np.load(path) as saved:
                    made_with = json.loads(str(saved["settings"])) if "settings" in saved else {}
                if made_with != extra:
                    raise SystemExit(f"{path} was made with --set {made_with or 'nothing'}, not "
                                     f"{extra or 'nothing'}: pass --force to rerun it, or another --out")
                print(f"{path} exists, skipped", flush=True)
                continue
            case = jaxmps.make_case("reef_fsi", **{**kw, "dt": dt, "model": model,
                                                   "coupling": coupling, "H": max(heights)})
            batch, coords = grid(case.params, paddle_H=heights)
            t0 = time.time()
            out = ensemble(case, batch, n_steps, chunk=50)
            out = {k: np.asarray(v) for k, v in out.items()}
            wall = time.time() - t0
            print(f"{model} {coupling}: {len(heights)} heights x {n_steps} steps in {wall:.0f} s "
                  f"(status {out['status'][:, -1].tolist()})", flush=True)
            np.savez(path, heights=np.asarray(heights), wall_s=wall, settings=json.dumps(extra),
                     Pw_z=np.asarray(case.settings["Pw_z"]), Ps_z=np.asarray(case.settings["Ps_z"]),
                     base=case.settings["structure_base"], n_particles=case.n_particles,
                     **{k: out[k] for k in ("time", "Fw", "Fs", "structure_pressure",
                                            "structure_pressure_avg", "tip_displacement",
                                            "Pw_profile", "Ps_profile", "shape", "gauge_WH",
                                            "status", "cg_iterations")})


def summarize(out_dir):
    from jaxmps.analysis.signals import moving_average

    rows, data = [], {}
    for name in sorted(os.listdir(out_dir)):
        if not name.endswith(".npz"):
            continue
        model, coupling = name[:-4].split("_", 1)
        d = dict(np.load(os.path.join(out_dir, name)))
        data[(model, coupling)] = d
        for b, H in enumerate(d["heights"]):
            t = d["time"][b]
            ok = d["status"][b] == 0
            fw, fs = d["Fw"][b][ok], d["Fs"][b][ok]
            tip = d["tip_displacement"][b][ok, 0]
            p_avg = moving_average(t[ok], d["structure_pressure_avg"][b][ok], 0.1)
            i = int(np.argmax(fw))
            still = (t[ok] >= STILL[0]) & (t[ok] < STILL[1])
            rows.append({
                "model": model, "coupling": coupling, "H": float(H),
                "steps_ok": int(ok.sum()), "status_end": int(d["status"][b][-1]),
                "gauge_WH_crest": float(moving_average(t[ok], d["gauge_WH"][b][ok], 0.05).max()),
                "Fw_peak": float(fw.max()), "Fw_peak_time": float(t[ok][i]),
                "Fs_peak": float(fs.max()), "Fs_at_Fw_peak": float(fs[i]),
                "Fw_over_Fs_peak": float(fw.max() / fs.max()) if fs.max() > 0 else float("nan"),
                "Fw_minus_Fs_max": float(np.max(np.abs(fw - fs))),
                "tip_dx_peak": float(tip.max()), "tip_dx_peak_time": float(t[ok][int(np.argmax(tip))]),
                "p_structure_avg_peak": float(p_avg.max()),
                "Fw_std_still": float(np.std(fw[still])) if still.any() else float("nan"),
                "p_structure_avg_still": float(np.mean(p_avg[still])) if still.any() else float("nan"),
                "p_structure_raw_peak": float(d["structure_pressure"][b][ok].max()),
                "wall_s": float(d["wall_s"]), "cg_mean": float(d["cg_iterations"][b][ok].mean()),
            })
    return rows, data


def figures(data, out_dir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from jaxmps.analysis.signals import moving_average

    colors = {"bp": "tab:red", "ip1": "tab:blue"}
    # Fig. 5: structure pressure (0.1 s x 0.01 m average), H = 0.02 and 0.07, BP vs IP1
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for ax, H in zip(axes, (0.02, 0.07)):
        for (model, coupling), d in data.items():
            if coupling != "conservative":
                continue
            b = int(np.argmin(np.abs(d["heights"] - H)))
            t = d["time"][b]
            ax.plot(t, moving_average(t, d["structure_pressure_avg"][b], 0.1), color=colors.get(model),
                    label=model.upper())
        ax.set(title=f"H = {H:.2f} m", xlabel="t (s)", ylabel="pressure 0.02 m above reef (Pa)")
        ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "fig5_structure_pressure.png"), dpi=120)
    plt.close(fig)
    def pair(ax, model, fluid_side, received, marks, names):
        """One model's fluid-side and received curves in its colour."""
        ax.plot(*fluid_side, marks[0], color=colors.get(model), label=f"{model.upper()} {names[0]}")
        ax.plot(*received, marks[1], color=colors.get(model), label=f"{model.upper()} {names[1]}")

    def finish(fig, axes, ylabel, name):
        axes[0].set_ylabel(ylabel)
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, name), dpi=120)
        plt.close(fig)

    def runs_of(coupling):
        return [(m, d) for (m, c), d in data.items() if c == coupling]

    # Fig. 6: Pw(z) vs Ps(z) at the time of peak Fw, H = 0.07
    fig, axes = plt.subplots(1, 2, figsize=(9, 4), sharey=True)
    for ax, coupling in zip(axes, ("conservative", "study")):
        for model, d in runs_of(coupling):
            b = int(np.argmax(d["heights"]))
            i = int(np.argmax(d["Fw"][b]))
            base = float(d["base"])
            pair(ax, model, (d["Pw_profile"][b, i], d["Pw_z"] - base),
                 (d["Ps_profile"][b, i], d["Ps_z"] - base), ("-", "--"),
                 ("Pw (fluid side)", "Ps (received)"))
        ax.set(title=f"{coupling} coupling, H = 0.07 m, t of peak Fw", xlabel="pressure (Pa)",
               ylim=(0, 0.15))
        ax.legend(fontsize=7)
    finish(fig, axes, "height above the reef (m)", "fig6_profiles.png")
    # Fig. 7: peak Fw and Fs against H
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, coupling in zip(axes, ("conservative", "study")):
        for model, d in runs_of(coupling):
            pair(ax, model, (d["heights"], d["Fw"].max(axis=1)), (d["heights"], d["Fs"].max(axis=1)),
                 ("o-", "s--"), ("Fw", "Fs"))
        ax.set(title=f"{coupling} coupling", xlabel="H (m)")
        ax.legend(fontsize=8)
    finish(fig, axes, "peak force (N/m)", "fig7_forces.png")
    # Fig. 8: structure shapes around the maximum deformation, H = 0.07
    fig, axes = plt.subplots(1, 2, figsize=(8, 4), sharey=True)
    for ax, model in zip(axes, ("bp", "ip1")):
        d = data.get((model, "conservative"))
        if d is None:
            continue
        b = int(np.argmax(d["heights"]))
        tip = d["tip_displacement"][b, :, 0]
        i = int(np.argmax(tip))
        dt = d["time"][b, 1] - d["time"][b, 0]
        for off in (-0.2, -0.1, 0.0, 0.1, 0.2):
            j = int(np.clip(i + round(off / dt), 0, len(tip) - 1))
            xz = d["shape"][b, j]
            ax.plot(xz[:, 0], xz[:, 1], label=f"t = {d['time'][b, j]:.2f} s")
        ax.set(title=f"{model.upper()}: seaward face, H = 0.07 m", xlabel="x (m)")
        ax.legend(fontsize=7)
    finish(fig, axes, "z (m)", "fig8_shapes.png")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_set(ap, DEFAULTS, "reef_fsi keys of every run (MODEL.KEY: one model's), e.g. paddle_law=goring")
    add_preset(ap)
    add_sweep(ap, SWEEP)
    ap.add_argument("--t-end", type=float, default=5.5, help="simulated time, s")
    ap.add_argument("--out", default=os.path.join(RESULTS, "reef_fsi"), help="results folder")
    ap.add_argument("--force", action="store_true", help="rerun existing npz results")
    ap.add_argument("--plot-only", metavar="DIR", help="summarize and plot saved results")
    args = ap.parse_args(argv)
    out_dir = args.plot_only or args.out
    if not args.plot_only:
        run(args)
    rows, data = summarize(out_dir)
    write_json(os.path.join(out_dir, "reef_fsi.json"), {"rows": rows, "argv": sys.argv[1:]})
    print(f"{'model':5} {'coupling':12} {'H':>5} {'WH crest':>8} {'Fw peak':>8} {'Fs peak':>8} "
          f"{'Fw/Fs':>6} {'tip dx mm':>9} {'Fw sd still':>11} {'p avg still':>11} {'p avg':>7}")
    for r in rows:
        print(f"{r['model']:5} {r['coupling']:12} {r['H']:5.3f} {r['gauge_WH_crest']:8.4f} "
              f"{r['Fw_peak']:8.1f} {r['Fs_peak']:8.1f} {r['Fw_over_Fs_peak']:6.2f} "
              f"{1e3 * r['tip_dx_peak']:9.2f} {r['Fw_std_still']:11.1f} {r['p_structure_avg_still']:11.0f} "
              f"{r['p_structure_avg_peak']:7.0f}")
    figures(data, out_dir)


if __name__ == "__main__":
    main()
