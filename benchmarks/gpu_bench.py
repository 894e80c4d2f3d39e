"""GPU benchmark: the study's dam break at about 1M particles on one accelerator, steps/s.

Runs BP, IP1 and IP2 (``--models``) at dx = 0.00055 m (1.06M particles: 1.03M fluid, walls and
dummies) with the case's Courant-scaled Δt, on the default JAX device: compile + ``--warm`` steps,
then ``--steps`` timed steps; prints steps/s, ms/step, CG iterations per step and the
bandwidth estimate of one CG iteration, and writes ``benchmarks/results/gpu_<device>.json``.
Meant to finish in a few minutes on an H100/H200 (goal: >= 50 steps/s at 1M particles);
``--dx 0.02 --steps 3`` is a CPU smoke test of the script itself.

    python benchmarks/gpu_bench.py                       # float32 (tol 1e-5), all models
    python benchmarks/gpu_bench.py --float64 --models ip1
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

from _util import commit  # benchmarks/_util.py (the script's own folder is on sys.path)

HERE = os.path.dirname(os.path.abspath(__file__))


def cg_bytes(n: int, width: int, itemsize: int) -> int:
    """Bytes one Jacobi-PCG iteration moves at least: the packed table (indices int32 and
    coefficients), the diagonal, and ~8 passes over N-vectors (matvec in/out, 2 dot products,
    3 axpys, the preconditioner)."""
    return n * width * (4 + itemsize) + n * itemsize * (1 + 8)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.00055)
    ap.add_argument("--models", nargs="+", default=["bp", "ip1", "ip2"])
    ap.add_argument("--warm", type=int, default=5)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--float64", action="store_true")
    ap.add_argument("--bandwidth", type=float, default=3.35e12,
                    help="memory bandwidth for the estimate, B/s (H100 SXM: 3.35e12)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)

    import jax

    if args.float64:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxmps
    from jaxmps import solver

    dev = jax.devices()[0]
    print(f"device: {dev.device_kind} ({dev.platform}), jax {jax.__version__}", flush=True)
    rows = []
    for model in args.models:
        t = time.perf_counter()
        case = jaxmps.make_case("dam_break", dx=args.dx, model=model)
        build_s = time.perf_counter() - t
        cfg, prm = case.cfg, case.params
        warm = solver.make_chunk(cfg, case.model, case.probes, args.warm)
        t = time.perf_counter()
        state, _ = warm(case.state, prm, jnp.int32(args.warm))
        jax.block_until_ready(state)
        compile_s = time.perf_counter() - t
        chunk = solver.make_chunk(cfg, case.model, case.probes, args.steps)
        jax.block_until_ready(chunk(state, prm, jnp.int32(0)))  # compile, no step taken
        t = time.perf_counter()
        state, out = chunk(state, prm, jnp.int32(args.steps))
        jax.block_until_ready(state)
        wall = time.perf_counter() - t
        n = int(case.n_particles)
        it = float(np.mean(np.asarray(out["cg_iterations"])))
        item = jnp.dtype(state.position.dtype).itemsize
        limit_ms = 1e3 * cg_bytes(n, cfg.ppe_width, item) / args.bandwidth
        row = {"model": model, "particles": n, "dx": args.dx, "dt": case.dt,
               "dtype": str(state.position.dtype), "cg_tol": cfg.cg_tol,
               "coarse_capacities": list(cfg.coarse_capacities),
               "status": int(state.status), "build_s": build_s, "compile_plus_warm_s": compile_s,
               "steps_per_s": args.steps / wall, "ms_per_step": 1e3 * wall / args.steps,
               "cg_iterations_per_step": it,
               "cg_iteration_bandwidth_limit_ms": limit_ms,
               "particle_steps_per_s": n * args.steps / wall}
        rows.append(row)
        print(f"{model:4s} N {n:,}  {row['steps_per_s']:7.2f} steps/s  {row['ms_per_step']:8.1f} "
              f"ms/step  CG {it:6.1f} it/step  (bandwidth floor {1e3 * limit_ms:.1f} us/it)  "
              f"compile+warm {compile_s:.1f} s  status {row['status']}", flush=True)

    res = {"device": dev.device_kind, "platform": dev.platform, "host": platform.platform(),
           "jax": jax.__version__, "commit": commit(), "rows": rows}
    name = dev.device_kind.replace(" ", "_").replace("/", "_")
    out = args.out or os.path.join(HERE, "results", f"gpu_{name}.json")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as f:
        json.dump(res, f, indent=2)
    print(f"wrote {out}")
    return res



if __name__ == "__main__":
    main()
