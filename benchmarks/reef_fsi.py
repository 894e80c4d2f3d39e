"""The study's Fig. 5-8: an elastic structure on the reef hit by solitary waves (``reef_fsi``).

For each pressure model (BP, IP1) and coupling (conservative, study) the five wave heights run as
one vmapped ensemble over the traced paddle height ``paddle_H`` (one compilation per model and
coupling). Writes ``reef_fsi.json`` and the figures ``fig5_structure_pressure.png``,
``fig6_profiles.png``, ``fig7_forces.png``, ``fig8_shapes.png`` into ``--out``.

    python benchmarks/reef_fsi.py                       # dx 0.02, dt 2e-3 (BP 1e-3), 5.5 s, 5 heights
    python benchmarks/reef_fsi.py --couplings study --models bp,ip1 --out benchmarks/results/reef_study
    python benchmarks/reef_fsi.py --plot-only benchmarks/results/reef_fsi   # figures from saved npz
    python benchmarks/reef_fsi.py --set paddle_law=goring   # the paddle law of the 2026-12-14 table

``--set KEY=VALUE`` passes any ``reef_fsi`` case key (``jaxmps cases --keys reef_fsi``) to every run. They are
stored in each npz, and a saved result made with other keys is refused, not reused (``--force``
reruns it, or choose another ``--out``).

Partial results are saved after every (model, coupling) as ``<model>_<coupling>.npz``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HEIGHTS = (0.020, 0.035, 0.050, 0.060, 0.070)
#: window of still water at the structure, s: after the start, before the largest wave
#: (0.07 m) reaches it (its Fw rises from about 2.1 s at dx 0.02)
STILL = (1.0, 2.0)


def run(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxmps
    from jaxmps.ensemble import ensemble, grid
    from _util import parse_set

    extra = parse_set(args.set)

    os.makedirs(args.out, exist_ok=True)
    heights = [float(h) for h in args.heights.split(",")]
    for model in args.models.split(","):
        dt = args.dt_bp if model == "bp" else args.dt
        n_steps = int(round(args.t_end / dt))
        for coupling in args.couplings.split(","):
            path = os.path.join(args.out, f"{model}_{coupling}.npz")
            if os.path.exists(path) and not args.force:
                with np.load(path) as saved:
                    made_with = json.loads(str(saved["settings"])) if "settings" in saved else {}
                if made_with != extra:
                    raise SystemExit(f"{path} was made with --set {made_with or 'nothing'}, not "
                                     f"{extra or 'nothing'}: pass --force to rerun it, or another --out")
                print(f"{path} exists, skipped", flush=True)
                continue
            case = jaxmps.make_case("reef_fsi", dx=args.dx, dt=dt, model=model,
                                    coupling=coupling, H=max(heights), solid_dx=args.solid_dx,
                                    **extra)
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
    from jaxmps.analysis import moving_average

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
    from jaxmps.analysis import moving_average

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
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--dt", type=float, default=2e-3)
    ap.add_argument("--dt-bp", type=float, default=1e-3,
                    help="BP's time step (at 2e-3 its still-water noise breaks the run before the "
                         "wave arrives, measured at dx 0.02)")
    ap.add_argument("--solid-dx", type=float, default=0.005)
    ap.add_argument("--t-end", type=float, default=5.5)
    ap.add_argument("--heights", default=",".join(str(h) for h in HEIGHTS))
    ap.add_argument("--models", default="bp,ip1")
    ap.add_argument("--couplings", default="conservative,study")
    ap.add_argument("--out", default="benchmarks/results/reef_fsi")
    ap.add_argument("--force", action="store_true", help="rerun existing npz results")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="reef_fsi case keys for every run, e.g. paddle_law=goring grad_correction=1")
    ap.add_argument("--plot-only", metavar="DIR", help="summarize and plot saved results")
    args = ap.parse_args(argv)
    out_dir = args.plot_only or args.out
    if not args.plot_only:
        run(args)
    rows, data = summarize(out_dir)
    with open(os.path.join(out_dir, "reef_fsi.json"), "w") as f:
        json.dump({"rows": rows, "argv": sys.argv[1:]}, f, indent=1)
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
