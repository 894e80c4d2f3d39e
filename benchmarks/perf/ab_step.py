"""Same-process A/B of case settings: ms per step of variants compiled side by side, timed alternately.

Measures, per variant: wall ms/step (minimum and median of ``--reps`` alternating ``--length``-step
scans), the ratio to the first variant, CPU ms/step of all threads, CG iterations per step, compile
time (s) and the run's status. No external reference: the first variant is the baseline.

    python benchmarks/perf/ab_step.py --variants ppe_pack=true ppe_pack=false
    python benchmarks/perf/ab_step.py --set dx=0.005 --t0 0.05 --variants ppe_pack=true ppe_pack=false
    python benchmarks/perf/ab_step.py --set model=bp --variants coarse_cell=4 coarse_cell=5 --reps 15
    python benchmarks/perf/ab_step.py --case solitary_wave --t0 1.5 --variants coarse_refresh=1 -

On a shared machine the same command varies by 10-50 % from minute to minute, so two runs made apart
compare the machine, not the code. Here every variant (``[model:]key=value[,key=value]``: case keys
over ``--set``'s, ``-`` for none) is compiled in one process and timed on the same state: the case
(``--set`` keys, defaults model=ip1 dx=0.01) run to ``--t0`` (probes off: they are timed apart).
The minimum is the figure to compare.

Runtime on the 2-core CPU: about 1 min for two variants at dx 0.01 (the run to t0 = 0.25 s, one
compile per variant, 15 x 2 x 20 steps at 7-13 ms); several minutes at dx 0.0025.

Writes ``benchmarks/results/ab_step_<tag>.json``.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps import solver  # noqa: E402
from jaxmps.numerics import ppe  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, alternate, case_keys, commit, parse_variant, run_to, write_json  # noqa: E402

DEFAULTS = {"model": "ip1", "dx": 0.01}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="dam_break", help="case name (jaxmps cases)")
    add_set(ap, DEFAULTS, "keys of every variant")
    ap.add_argument("--variants", nargs="+", required=True, metavar="[MODEL:]KEY=VALUE[,KEY=VALUE]",
                    help="the settings compared; - for --set's alone")
    ap.add_argument("--t0", type=float, default=0.25, help="simulated time before timing, s")
    ap.add_argument("--reps", type=int, default=15, help="alternating rounds")
    ap.add_argument("--length", type=int, default=20, help="steps per timed scan")
    ap.add_argument("--tag", default="default", help="results file tag")
    args = ap.parse_args(argv)
    keys = case_keys(args, DEFAULTS)

    base = jaxmps.make_case(args.case, **keys)
    state = run_to(solver.make_chunk(base.cfg, (), 50), base.state, base.params,
                   args.t0, 50)

    scans, states, cases, rows = {}, {}, {}, []
    for v in args.variants:
        model, vkeys = parse_variant(v, keys["model"])
        case = jaxmps.make_case(args.case, **{**keys, **vkeys, "model": model})
        if case.state.position.shape != state.position.shape:
            raise SystemExit(f"variant {v!r} changes the particle layout: not comparable on one state")
        cases[v] = case
    # variants with other coarse layouts (aggregates, grids) cannot share the state's kept level:
    # then every variant starts from its own placeholder, rebuilt at the first step of each timed
    # scan (so each pays its refresh; a --length that is a multiple of the variants'
    # coarse_refresh gives the refresh rate of a long run)
    fresh = state.coarse is not None and any(
        c.state.coarse is None or not ppe.same_layout(state.coarse, c.state.coarse)
        for c in cases.values())
    for v, case in cases.items():
        if args.t0 == 0:  # from the release: each variant's own initial state (its own table width)
            vstate = case.state
        else:
            vstate = state.replace(coarse=case.state.coarse) if fresh else state
        states[v] = vstate
        scans[v] = jax.jit(lambda s, p, cfg=case.cfg: solver.scan_steps(s, p, cfg, (), args.length))
        t = time.perf_counter()
        out = jax.block_until_ready(scans[v](vstate, case.params))
        rows.append({"variant": v, "compile_s": time.perf_counter() - t, "params": case.params,
                     "cg_iterations": float(np.mean(np.asarray(out[1]["cg_iterations"]))),
                     "status": int(out[0].status), "coarse_refresh": case.cfg.coarse_refresh,
                     "coarse_capacities": list(case.cfg.coarse_capacities)})
    ms, cpu, _ = alternate({i: (lambda v=r["variant"], p=r["params"]: scans[v](states[v], p))
                          for i, r in enumerate(rows)}, args.reps, args.length)
    for i, r in enumerate(rows):
        r["ms"], r["cpu_ms"] = ms[i], cpu[i]
    print(f"{args.case} {keys['model']} dx {keys['dx']:g}, {state.position.shape[0]} particles, from t = "
          f"{float(state.time):.3f} s, {args.reps} alternating {args.length}-step scans\n"
          "| variant | ms/step min | median | / first (min) | CPU ms/step min | / first | CG it/step | compile s | status |\n"
          "|---|---|---|---|---|---|---|---|---|")
    first, first_cpu = min(rows[0]["ms"]), min(rows[0]["cpu_ms"])
    for r in rows:
        r.pop("params")
        r["min_ms"], r["median_ms"] = min(r["ms"]), float(np.median(r["ms"]))
        r["min_cpu_ms"] = min(r["cpu_ms"])
        print(f"| {r['variant']} | {r['min_ms']:.2f} | {r['median_ms']:.2f} | {r['min_ms'] / first:.2f} | "
              f"{r['min_cpu_ms']:.2f} | {r['min_cpu_ms'] / first_cpu:.2f} | "
              f"{r['cg_iterations']:.1f} | {r['compile_s']:.1f} | {r['status']} |")
    write_json(os.path.join(RESULTS, f"ab_step_{args.tag}.json"), {
        "benchmark": "ab_step", "commit": commit(), "jax": jax.__version__, "device": str(jax.devices()[0]),
        "platform": platform.platform(), "dtype": "float64", "case": args.case, "model": keys["model"],
        "dx": keys["dx"], "t0": float(state.time), "n_particles": int(state.position.shape[0]),
        "length": args.length, "reps": args.reps, "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
