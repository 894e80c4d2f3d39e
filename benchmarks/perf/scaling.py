"""Scaling with N: cost per step, CG iterations per step and cost per CG iteration.

Measures the study's dam break refined from dx = 0.01 to 0.00125 m (4,428 -> 214,428 particles), each
size in its own subprocess (memory and compile caches do not mix). Per size: compile + ``--warm``
steps from the release (s), then wall ms/step over ``--steps`` steps (the same steps timed ``--reps``
times from the same state, the minimum reported, the CPU time of all threads beside it), mean CG
iterations per step, and the cost of one Jacobi-PCG iteration measured alone on that step's system
(ms). Fits log-log slopes against N. Reference: the speed target, a slope of the cost per step
<= 1.15. Dt is the case's Courant-scaled default, so the same number of steps is the same Courant
history at every size; at fine dx that is early in the collapse (the impact-phase cost at dx 0.01 is
``bench_dam_break.py --t0 0.2``).

    python benchmarks/perf/scaling.py --warm 10 --steps 32
    python benchmarks/perf/scaling.py --set preconditioner=jacobi --sweep dx=0.01,0.005
    python benchmarks/perf/scaling.py --float32 --coarse-size 0.04

Runtime on the 2-core CPU: about 4 min for ``--warm 10 --steps 32`` (0.45-0.93 s a step at 214k
particles, measured 2026-12-18), the 214k size most of it. ``--set`` takes any ``dam_break`` key
(defaults model=ip1 preconditioner=additive); ``--coarse-size`` fixes the two-level aggregates in
metres (coarse_cell = size / dx at every dx; 0: the case's own sizing).

Writes ``benchmarks/results/scaling_<model>[_f32][_<preconditioner>].json`` and the log-log plot
``scaling_<...>.png`` beside it.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, add_sweep, alternate, case_keys, commit, parse_sweep, ppe_system, write_json  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULTS = {"model": "ip1", "preconditioner": "additive"}
SWEEP = {"dx": [0.01, 0.005, 0.0025, 0.00125]}
#: one size in a fresh process: imports this file and prints one()'s row as JSON
CHILD = ("import json, sys; sys.path.insert(0, sys.argv[1]); import scaling; "
         "print(json.dumps(scaling.one(**json.loads(sys.argv[2]))))")


def one(dx: float, keys: dict, warm: int, steps: int, float32: bool, coarse_size: float,
        reps_timed: int = 3) -> dict:
    """Measure one size in this process (``keys``: the dam_break keys besides dx)."""
    import jax

    if not float32:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxmps
    from jaxmps import solver
    from jaxmps.numerics import ppe

    model, precond = keys["model"], keys["preconditioner"]
    extra = {} if precond == "jacobi" or not coarse_size else {"coarse_cell": coarse_size / dx}
    case = jaxmps.make_case("dam_break", **{**keys, "dx": dx, **extra})
    cfg, prm = case.cfg, case.params
    t = time.perf_counter()
    warm_chunk = solver.make_chunk(cfg, case.probes, warm)
    state, _ = warm_chunk(case.state, prm, jnp.int32(warm))
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t
    chunk = solver.make_chunk(cfg, case.probes, steps)
    state1, _ = chunk(state, prm, jnp.int32(0))  # compile the timed chunk (no step taken)
    jax.block_until_ready(state1)
    # the same steps from the same state, reps_timed times: the minimum is the figure
    walls, cpus, last = alternate({"run": lambda: chunk(state, prm, jnp.int32(steps))},
                                  reps_timed, steps)
    walls, cpus = walls["run"], cpus["run"]  # ms per step
    state, out = last["run"]
    wall, cpu = min(walls) * steps / 1e3, min(cpus) * steps / 1e3  # s per timed chunk
    if int(state.status):
        raise SystemExit(f"dx={dx}: run failed, status {int(state.status)}")
    iters = float(np.mean(np.asarray(out["cg_iterations"])))

    # one CG iteration alone: the packed system of the last state, a fixed iteration count
    system = ppe_system(state, cfg, prm)
    n_it = 50
    run = jax.jit(lambda s: ppe.pcg(s.matvec, s.rhs, jnp.zeros_like(s.rhs), ppe.jacobi(s),
                                    0.0, n_it)[0])
    jax.block_until_ready(run(system))
    reps = max(1, int(2e5 // case.n_particles))
    t = time.perf_counter()
    for _ in range(reps):
        r = run(system)
    jax.block_until_ready(r)
    it_ms = 1e3 * (time.perf_counter() - t) / (reps * (n_it + 2))  # + 2 matvecs outside the loop
    return {
        "dx": dx, "particles": int(case.n_particles), "dt": case.dt, "model": model,
        "dtype": str(state.position.dtype), "preconditioner": precond,
        "compile_plus_warm_s": compile_s, "warm_steps": warm, "timed_steps": steps,
        "simulated_time_s": float(state.time), "ms_per_step": 1e3 * wall / steps,
        "ms_per_step_median": float(np.median(walls)), "timed_reps": reps_timed,
        "cpu_ms_per_step": 1e3 * cpu / steps,
        "cg_iterations_per_step": iters, "ms_per_cg_iteration": it_ms,
        "ppe_width": cfg.ppe_width, "ppe_pack": cfg.ppe_pack, "coarse_cell_l0": cfg.coarse_cell,
        "coarse_capacity": cfg.coarse_capacity, "coarse_levels": list(cfg.coarse_levels),
        "coarse_refresh": cfg.coarse_refresh, "max_neighbors": cfg.max_neighbors,
        "particle_steps_per_s": case.n_particles * steps / wall,
    }


def fit(xs, ys) -> float:
    import numpy as np

    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    n = np.array([r["particles"] for r in rows], float)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for key, label, m in [("ms_per_step", "ms per step", "o-"),
                          ("cg_iterations_per_step", "CG iterations per step", "s-"),
                          ("ms_per_cg_iteration", "ms per CG iteration", "^-")]:
        y = np.array([r[key] for r in rows])
        ax.loglog(n, y, m, label=f"{label} (slope {fit(n, y):.2f})")
    y0 = rows[0]["ms_per_step"]
    for p, ls in [(1.0, ":"), (1.15, "--")]:
        ax.loglog(n, y0 * (n / n[0]) ** p, "k" + ls, lw=0.8, label=f"N^{p:g} from the first point")
    ax.set_xlabel("particles N")
    ax.set_title(f"dam break, {rows[0]['model']}, {rows[0]['dtype']}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "dam_break keys")
    add_sweep(ap, SWEEP)
    ap.add_argument("--warm", type=int, default=20, help="steps before timing (compile included)")
    ap.add_argument("--steps", type=int, default=10, help="timed steps")
    ap.add_argument("--reps", type=int, default=3,
                    help="timings of the same steps per size; the minimum is reported")
    ap.add_argument("--coarse-size", type=float, default=0.0,
                    help="aggregate side of the two-level preconditioner, m (fixed in metres, so "
                         "the coarse problem keeps its size while dx shrinks); 0 = the case's "
                         "auto sizing, as a user gets it")
    ap.add_argument("--float32", action="store_true", help="single precision (default float64)")
    ap.add_argument("--out", default=None, help="JSON path (default: see above)")
    args = ap.parse_args(argv)
    keys = case_keys(args, DEFAULTS)
    keys.pop("dx", None)  # the sweep's
    model, precond = keys["model"], keys["preconditioner"]

    rows = []
    for dx in parse_sweep(args.sweep, SWEEP, allowed=SWEEP)["dx"]:
        job = {"dx": dx, "keys": keys, "warm": args.warm, "steps": args.steps,
               "float32": args.float32, "coarse_size": args.coarse_size, "reps_timed": args.reps}
        proc = subprocess.run([sys.executable, "-c", CHILD, HERE, json.dumps(job)],
                              capture_output=True, text=True)
        if proc.returncode:  # report and go on with the other sizes
            print(f"dx={dx} failed:\n{(proc.stdout + proc.stderr)[-1500:]}", flush=True)
            continue
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(f"dx {dx:<8g} N {r['particles']:>7d}  {r['ms_per_step']:9.1f} ms/step  "
              f"{r['cg_iterations_per_step']:6.1f} CG it  {r['ms_per_cg_iteration']:7.3f} ms/it",
              flush=True)

    import jax

    n = [r["particles"] for r in rows]
    slopes = {k: fit(n, [r[k] for r in rows]) for k in
              ("ms_per_step", "cpu_ms_per_step", "cg_iterations_per_step", "ms_per_cg_iteration")
              } if len(rows) > 1 else {}
    res = {"case": "dam_break", "model": model, "device": jax.devices()[0].device_kind,
           "jax": jax.__version__, "commit": commit(), "rows": rows, "loglog_slopes": slopes}
    tag = f"{model}{'_f32' if args.float32 else ''}{'' if precond == 'jacobi' else '_' + precond}"
    out = args.out or os.path.join(RESULTS, f"scaling_{tag}.json")
    write_json(out, res, indent=2)
    if len(rows) > 1:
        plot(rows, out[:-5] + ".png")
    print("\n| particles | dx (m) | Δt (s) | ms/step min (median) | CPU ms/step | CG it/step | ms/CG it "
          "| compile+warm (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['particles']:,} | {r['dx']:g} | {r['dt']:.3g} | {r['ms_per_step']:.1f} "
              f"({r['ms_per_step_median']:.1f}) | {r['cpu_ms_per_step']:.1f} | "
              f"{r['cg_iterations_per_step']:.1f} | {r['ms_per_cg_iteration']:.3f} | "
              f"{r['compile_plus_warm_s']:.1f} |")
    if slopes:
        print("log-log slopes vs N: " + ", ".join(f"{k} {v:.2f}" for k, v in slopes.items()))
    return res


if __name__ == "__main__":
    main()
