"""What float32 costs in accuracy and what it saves in time.

Measures the same runs in float64 (CG to 1e-8) and float32 (CG to 1e-5, the float32 default: below
~1e-6 a float32 residual stagnates), per model (``--sweep model=bp,ip1``): the hydrostatic tank's
bottom pressure over the last third of ``--t-hydro`` s (Pa, against rho g H = 4,905 Pa), and the
study's dam break over ``--t-dam`` s: the largest surge-front difference (m), the right-wall
pressure peak and its RMS difference (Pa), ms/step and CG iterations of each run (same process, so
the ratio is fair). The float64 run is the reference of the float32 one.

    python benchmarks/perf/precision.py
    python benchmarks/perf/precision.py --set dx=0.01 --sweep model=ip1

Runtime on the 2-core CPU: about 3 min for the default (dx 0.02, two models, 8 runs; estimate).
``--set`` keys (default dx=0.02) go to both cases.

Writes ``benchmarks/results/precision.json``.
"""
from __future__ import annotations

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, add_sweep, case_keys, parse_sweep, write_json  # noqa: E402

DEFAULTS = {"dx": 0.02}
SWEEP = {"model": ["bp", "ip1"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "keys of both cases")
    add_sweep(ap, SWEEP)
    ap.add_argument("--t-dam", type=float, default=0.6, help="dam break, simulated s")
    ap.add_argument("--t-hydro", type=float, default=1.5, help="hydrostatic tank, simulated s")
    ap.add_argument("--out", default=os.path.join(RESULTS, "precision.json"), help="JSON path")
    args = ap.parse_args(argv)
    keys = case_keys(args, DEFAULTS)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxmps
    from jaxmps.core.constants import G

    rows = []
    for model in parse_sweep(args.sweep, SWEEP, allowed=SWEEP)["model"]:
        runs = {}
        kw = {**keys, "model": model}
        for dtype in (jnp.float64, jnp.float32):
            h = jaxmps.simulate(jaxmps.make_case("hydrostatic", dtype=dtype, **kw), args.t_hydro,
                                keep_frames=False)
            d = jaxmps.simulate(jaxmps.make_case("dam_break", dtype=dtype, **kw), args.t_dam,
                                keep_frames=False)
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
            "model": model, "dx": keys["dx"],
            "hydro_bottom_p_float64": late_mean(h64), "hydro_bottom_p_float32": late_mean(h32),
            "rho_g_H": 1000.0 * G * 0.5,  # the hydrostatic case's default depth H = 0.5 m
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
    write_json(args.out, {"jax": jax.__version__, "device": jax.devices()[0].device_kind,
                          "rows": rows}, indent=2)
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


if __name__ == "__main__":
    main()
