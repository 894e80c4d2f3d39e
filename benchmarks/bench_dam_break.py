"""Benchmark: the study's dam break (default dx = 0.01 m), compile time and steady-state cost.

Prints a short table and writes JSON (device, versions, particle count, dtype, commit, compile s,
ms/step, CG iterations/step, particle-steps/s, and a phase breakdown) to
``benchmarks/results/dam_break_<model>_<dx>.json``.

    python benchmarks/bench_dam_break.py [--dx 0.01] [--model bp] [--steps 300] [--float32]

The run starts at the column's release; steps are timed after a warm-up chunk that includes the
compilation, over ``--steps`` steps of the collapse (the most CG-intensive phase is the impact,
so ``--t0`` can start the timing later in the run).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

from _util import alternate, commit, ppe_system, run_to  # benchmarks/_util.py (the script's own folder is on sys.path)



def _timeit(fn, *args, n=20):
    import jax

    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(n):  # the median of single calls: robust to the shared machine's noise
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return sorted(times)[len(times) // 2]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--model", default="bp")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--t0", type=float, default=0.0, help="simulated time to skip before timing, s")
    ap.add_argument("--chunk", type=int, default=50)
    ap.add_argument("--float32", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="any case key, e.g. --set preconditioner=two_level")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)

    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import jaxmps
    from jaxmps import neighbors, solver

    kw = {"dx": args.dx, "model": args.model}
    if args.dt:
        kw["dt"] = args.dt
    kw.update(item.split("=", 1) for item in args.set)  # strings: make_case parses them
    case = jaxmps.make_case("dam_break", **kw)
    cfg, prm = case.cfg, case.params
    chunk = solver.make_chunk(cfg, case.model, case.probes, args.chunk)
    state = case.state
    t = time.perf_counter()
    state, _ = chunk(state, prm, jnp.int32(args.chunk))
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t
    state = run_to(chunk, state, prm, args.t0, args.chunk)
    iters = []
    n_chunks = max(1, args.steps // args.chunk)
    t = time.perf_counter()
    for _ in range(n_chunks):
        state, out = chunk(state, prm, jnp.int32(args.chunk))
        iters.append(out["cg_iterations"])
    jax.block_until_ready(state)
    wall = time.perf_counter() - t
    if int(state.status):
        raise SystemExit(f"benchmark run failed: status {int(state.status)}")
    steps = n_chunks * args.chunk
    ms_step = 1e3 * wall / steps
    cg = float(jnp.mean(jnp.concatenate(iters)))
    n = int(case.n_particles)

    # phase breakdown at the final state: neighbour build, one matvec of the PPE as the step
    # builds it (packed above 10,000 particles: cfg.ppe_pack),
    # one single step, and the same step with the CG capped at one iteration (= all but CG)
    s = state
    build = jax.jit(lambda x: neighbors.build(x, s.active, cfg, jnp.int32(0), s.kind))  # as the step
    t_build = _timeit(build, s.position)
    system = ppe_system(s, cfg, prm)
    mv = jax.jit(lambda p: jax.lax.fori_loop(0, 50, lambda i, q: system.matvec(q) * 1e-3 + q, p))
    t_matvec = _timeit(mv, s.pressure[:cfg.rows], n=5) / 50  # the system's rows
    step1 = jax.jit(lambda s: solver.step(s, prm, cfg, case.model))
    cfg1 = cfg.replace(cg_maxiter=1)
    step0 = jax.jit(lambda s: solver.step(s, prm, cfg1, case.model))
    jax.block_until_ready((step1(s), step0(s)))  # compiled before timing
    # alternately, minima: the drift between two separate medians could make the CG's share negative
    ms, _, _ = alternate({"step": lambda: step1(s), "rest": lambda: step0(s)}, 15, 1)
    t_step, t_rest = 1e-3 * min(ms["step"]), 1e-3 * min(ms["rest"])

    res = {
        "case": "dam_break", "model": args.model, "dx": args.dx, "dt": case.dt,
        "particles": n, "kinds": case.kind_counts(),
        "dtype": str(state.position.dtype), "device": jax.devices()[0].device_kind,
        "platform": platform.platform(), "jax": jax.__version__, "commit": commit(),
        "compile_plus_first_chunk_s": compile_s, "timed_steps": steps,
        "ms_per_step": ms_step, "s_per_simulated_s": ms_step * 1e-3 / case.dt,
        "cg_iterations_per_step": cg, "particle_steps_per_s": n * steps / wall,
        "max_neighbors": cfg.max_neighbors, "preconditioner": cfg.preconditioner,
        "cg_tol": cfg.cg_tol,
        "phases_ms": {"neighbour_build": 1e3 * t_build, "matvec_packed": 1e3 * t_matvec,
                      "single_step_jit": 1e3 * t_step, "step_without_cg": 1e3 * t_rest,
                      "cg": 1e3 * (t_step - t_rest)},
        "ppe_width": cfg.ppe_width, "ppe_pack": cfg.ppe_pack, "coarse_capacity": cfg.coarse_capacity,
    }
    out = args.out or os.path.join(os.path.dirname(__file__), "results",
                                   f"dam_break_{args.model}_{args.dx:g}_{cfg.preconditioner}.json")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as f:
        json.dump(res, f, indent=2)
    print(f"{'case':10s} {'model':5s} {'dx':>6s} {'N':>6s} {'dt':>8s} {'compile s':>9s} "
          f"{'ms/step':>8s} {'CG it':>6s} {'Mpart-steps/s':>13s} {'s/sim-s':>8s}")
    print(f"{'dam_break':10s} {args.model:5s} {args.dx:6g} {n:6d} {case.dt:8.1e} {compile_s:9.1f} "
          f"{ms_step:8.1f} {cg:6.1f} {res['particle_steps_per_s'] / 1e6:13.3f} "
          f"{res['s_per_simulated_s']:8.1f}")
    ph = res["phases_ms"]
    print(f"phases (ms, one step at the final state): {ph['single_step_jit']:.1f} = CG "
          f"{ph['cg']:.1f} + the rest {ph['step_without_cg']:.1f}; neighbour build "
          f"{ph['neighbour_build']:.2f}, {'packed' if cfg.ppe_pack else 'unpacked'} matvec {ph['matvec_packed']:.3f} "
          f"({cfg.preconditioner} preconditioner)")
    print(f"wrote {out}")
    return res


if __name__ == "__main__":
    main()
