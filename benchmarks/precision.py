"""Benchmark: what float32 costs in accuracy and what it saves in time.

The same runs in float64 (CG to 1e-8) and float32 (CG to 1e-5, the default for float32 states:
below ~1e-6 a float32 residual stagnates): the hydrostatic tank (bottom pressure, 1.5 s,
against rho g H) and the study's dam break (surge front and right-wall pressure, 0.6 s), each
model in ``--models``. Reports the differences and the ms/step of each run (same process, so
the ratio is fair), writes ``benchmarks/results/precision.json``.

    python benchmarks/precision.py [--dx 0.02] [--models bp ip1]
"""
from __future__ import annotations

import argparse
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--models", nargs="+", default=["bp", "ip1"])
    ap.add_argument("--t-dam", type=float, default=0.6)
    ap.add_argument("--t-hydro", type=float, default=1.5)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "precision.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxmps

    rows = []
    for model in args.models:
        runs = {}
        for dtype in (jnp.float64, jnp.float32):
            h = jaxmps.simulate(jaxmps.make_case("hydrostatic", dx=args.dx, model=model,
                                                 dtype=dtype), args.t_hydro, keep_frames=False)
            d = jaxmps.simulate(jaxmps.make_case("dam_break", dx=args.dx, model=model,
                                                 dtype=dtype), args.t_dam, keep_frames=False)
            runs[jnp.dtype(dtype).name] = (h, d)
        (h64, d64), (h32, d32) = runs["float64"], runs["float32"]

        def late_mean(run):  # the last third of the hydrostatic run
            t, v = run.probes["bottom_pressure"]
            v = np.asarray(v, float).ravel()
            return float(np.mean(v[len(v) * 2 // 3:]))

        tw, pw64 = d64.probes["wall_pressure"]
        _, pw32 = d32.probes["wall_pressure"]
        _, f64 = d64.probes["front"]
        _, f32 = d32.probes["front"]
        n = min(len(pw64), len(pw32))
        pw64, pw32 = np.asarray(pw64, float).ravel()[:n], np.asarray(pw32, float).ravel()[:n]
        f64, f32 = np.asarray(f64, float).ravel()[:n], np.asarray(f32, float).ravel()[:n]
        row = {
            "model": model, "dx": args.dx,
            "hydro_bottom_p_float64": late_mean(h64), "hydro_bottom_p_float32": late_mean(h32),
            "rho_g_H": 1000.0 * 9.81 * 0.5,  # the hydrostatic case's default depth H = 0.5 m
            "front_max_abs_diff_m": float(np.max(np.abs(f64 - f32))),
            "front_end_float64_m": float(f64[-1]), "front_end_float32_m": float(f32[-1]),
            "wall_p_peak_float64": float(pw64.max()), "wall_p_peak_float32": float(pw32.max()),
            "wall_p_rms_diff_Pa": float(np.sqrt(np.mean((pw64 - pw32) ** 2))),
            "wall_p_rms_float64_Pa": float(np.sqrt(np.mean(pw64 ** 2))),
            "ms_per_step_dam_float64": d64.summary["ms_per_step"],
            "ms_per_step_dam_float32": d32.summary["ms_per_step"],
            "cg_it_dam_float64": d64.summary["cg_iterations_mean"],
            "cg_it_dam_float32": d32.summary["cg_iterations_mean"],
        }
        rows.append(row)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"jax": jax.__version__, "device": jax.devices()[0].device_kind, "rows": rows},
                  f, indent=2)
    print("| model | hydro p_bottom f64 / f32 (ρgH) | front max diff (m) | wall p peak f64 / f32 (Pa) "
          "| wall p RMS diff / RMS (Pa) | ms/step f64 / f32 | CG it f64 / f32 |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['hydro_bottom_p_float64']:.0f} / {r['hydro_bottom_p_float32']:.0f} "
              f"({r['rho_g_H']:.0f}) | {r['front_max_abs_diff_m']:.4f} | "
              f"{r['wall_p_peak_float64']:.0f} / {r['wall_p_peak_float32']:.0f} | "
              f"{r['wall_p_rms_diff_Pa']:.0f} / {r['wall_p_rms_float64_Pa']:.0f} | "
              f"{r['ms_per_step_dam_float64']:.1f} / {r['ms_per_step_dam_float32']:.1f} | "
              f"{r['cg_it_dam_float64']:.0f} / {r['cg_it_dam_float32']:.0f} |")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
