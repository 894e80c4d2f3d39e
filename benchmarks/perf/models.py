"""Cost per step of every pressure model, relative to the first (BP), on the same case and dt.

Measures wall ms/step (minimum and median of ``--reps`` alternating ``--chunk``-step scans), CG
iterations per step, compile + first chunk (s) and the ratio to the first variant, on the study's
dam break at dx = 0.01 (timed from ``--t0-dam`` = 0.2 s: the surge and impact) and the reef with the
elastic structure (``reef_fsi``, dx = 0.02, its sub-steps included; timed after ``--warm`` steps of
wave generation). Every variant runs at the first variant's dt. Reference: the speed target, every
model within 1.3x of BP.

    python benchmarks/perf/models.py
    python benchmarks/perf/models.py --cases dam_break --variants bp ip1 ip2 ip2:shift=0.2,grad_correction=1

One process: each variant is run to the timed window, then the variants' scans alternate, so the
ratios compare like with like on a machine whose speed drifts. Each variant is
``model[:key=value,...]`` (case keys).

Runtime on the 2-core CPU: about 3 min for the default (two cases, three models, 10 rounds; estimate
from 7-9 ms a step, measured 2026-12-18).

Writes ``benchmarks/results/models.json``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, alternate, parse_variant, run_to, write_json  # noqa: E402

SETUPS = {"dam_break": {"dx": 0.01}, "reef_fsi": {"dx": 0.02}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(SETUPS), choices=list(SETUPS), help="cases timed")
    ap.add_argument("--variants", nargs="+", default=["bp", "ip1", "ip2"], metavar="MODEL[:KEY=VALUE,...]",
                    help="model names, each optionally with case keys: ip2:shift=0.2,alpha=0")
    ap.add_argument("--reps", type=int, default=10, help="timed chunks per model, alternating")
    ap.add_argument("--chunk", type=int, default=20, help="steps per timed chunk")
    ap.add_argument("--warm", type=int, default=100, help="reef: steps before timing")
    ap.add_argument("--t0-dam", type=float, default=0.2, help="dam break: simulated s before timing")
    ap.add_argument("--out", default=os.path.join(RESULTS, "models.json"), help="JSON path")
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxmps
    from jaxmps import solver

    rows = []
    for name in args.cases:
        dt, runs = None, []
        for model in args.variants:  # build, compile and run each variant to the timed window
            base, keys = parse_variant(model)
            kw = dict(SETUPS[name], model=base)
            kw.update(keys)
            if dt is not None:
                kw["dt"] = dt  # every model at the first model's time step
            case = jaxmps.make_case(name, **kw)
            dt = case.dt
            chunk = solver.make_chunk(case.cfg, case.probes, args.chunk)
            s, prm = case.state, case.params
            t = time.perf_counter()
            s, _ = chunk(s, prm, jnp.int32(args.chunk))
            jax.block_until_ready(s)
            compile_s = time.perf_counter() - t
            t_start = args.t0_dam if name == "dam_break" else args.warm * dt
            s = run_to(chunk, s, prm, t_start - 0.5 * dt, args.chunk)
            runs.append((model, case, chunk, s, prm, compile_s, t_start))
        ms, _, last = alternate(
            {model: (lambda chunk=chunk, s=s, prm=prm: chunk(s, prm, jnp.int32(args.chunk)))
             for model, case, chunk, s, prm, *_ in runs}, args.reps, args.chunk)
        its = {m: float(np.mean(np.asarray(last[m][1]["cg_iterations"]))) for m in last}
        status = {m: int(last[m][0].status) for m in last}
        for model, case, _chunk, _s, _prm, compile_s, t_start in runs:
            rows.append({"case": name, "model": model, "dx": SETUPS[name]["dx"], "dt": dt,
                         "particles": int(case.n_particles), "status": status[model],
                         "compile_plus_first_chunk_s": compile_s, "timed_from_s": t_start,
                         "ms_per_step": min(ms[model]),
                         "ms_per_step_median": float(np.median(ms[model])),
                         "cg_iterations_per_step": its[model],
                         "solid_substeps": case.cfg.solid.n_sub if case.cfg.solid else 0})
            print(f"{name:10s} {model:14s} {rows[-1]['ms_per_step']:7.1f} ms/step min "
                  f"({rows[-1]['ms_per_step_median']:.1f} median)  "
                  f"{rows[-1]['cg_iterations_per_step']:6.1f} CG it", flush=True)
    for r in rows:
        bp = next(b for b in rows if b["case"] == r["case"] and b["model"] == args.variants[0])
        r["ratio_to_" + args.variants[0]] = r["ms_per_step"] / bp["ms_per_step"]
    write_json(args.out, {"jax": jax.__version__, "device": jax.devices()[0].device_kind,
                          "rows": rows}, indent=2)
    key = "ratio_to_" + args.variants[0]
    print(f"\n| case | model | N | Δt (s) | ms/step min (median) | CG it/step | vs {args.variants[0]} |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['model']} | {r['particles']:,} | {r['dt']:.1e} | "
              f"{r['ms_per_step']:.1f} ({r['ms_per_step_median']:.1f}) | "
              f"{r['cg_iterations_per_step']:.0f} | {r[key]:.2f} |")


if __name__ == "__main__":
    main()
