"""Speed of the study's dam break (``dam_break``, default dx = 0.01 m, BP): compile time and
steady-state cost, with a phase breakdown.

Measures: compile + first chunk (s), wall ms per step over ``--steps`` steps, CG iterations per step,
particle-steps per second and simulated-time cost (s of wall time per simulated s), and one step at
the final state split into neighbour build, one PPE matvec, CG and the rest (ms). No reference: the
figures are compared between commits and settings (the speed target: <= 8 ms/step for IP1).

    python benchmarks/perf/bench_dam_break.py --set model=ip1 --steps 2000          # the whole run, 0 -> 1 s
    python benchmarks/perf/bench_dam_break.py --set model=ip1 --steps 300 --t0 0.2  # the impact phase
    python benchmarks/perf/bench_dam_break.py --set preconditioner=two_level dx=0.02 --float32

Runtime on the 2-core CPU: compile ~5 s, then 7-12 ms a step at dx 0.01 (measured 2026-12-18), so
about 30 s for the default 300 steps with the phase breakdown, about 45 s for ``--steps 2000``.
The run starts at the column's release; steps are timed after a warm-up chunk that includes the
compilation, from simulated time ``--t0`` (the impact, the CG-heaviest phase, is at 0.2-0.6 s).
``--set`` takes any ``dam_break`` key (defaults dx=0.01 model=bp), ``--preset`` an experiment
(``lobovsky_h300``) or settings (``corrected``).

Writes ``benchmarks/results/dam_break_<model>_<dx>_<preconditioner>.json`` (device, versions,
particles, dtype, commit, the figures above).
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_preset, add_set, alternate, case_keys, commit, ppe_system, run_to, write_json  # noqa: E402

DEFAULTS = {"dx": 0.01, "model": "bp"}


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
    add_set(ap, DEFAULTS, "dam_break keys, e.g. preconditioner=two_level")
    add_preset(ap)
    ap.add_argument("--steps", type=int, default=300, help="timed steps")
    ap.add_argument("--t0", type=float, default=0.0, help="simulated time to skip before timing, s")
    ap.add_argument("--chunk", type=int, default=50, help="steps per compiled chunk")
    ap.add_argument("--float32", action="store_true", help="single precision (default float64)")
    ap.add_argument("--out", default=None, help="JSON path (default: see above)")
    args = ap.parse_args(argv)

    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import jaxmps
    from jaxmps import solver
    from jaxmps.numerics import neighbors

    kw = case_keys(args, DEFAULTS, "dam_break")
    case = jaxmps.make_case("dam_break", **kw)
    model, dx = str(kw["model"]), float(kw["dx"])
    cfg, prm = case.cfg, case.params
    chunk = solver.make_chunk(cfg, case.probes, args.chunk)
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
    step1 = jax.jit(lambda s: solver.step(s, prm, cfg))
    cfg1 = cfg.replace(cg_maxiter=1)
    step0 = jax.jit(lambda s: solver.step(s, prm, cfg1))
    jax.block_until_ready((step1(s), step0(s)))  # compiled before timing
    # alternately, minima: the drift between two separate medians could make the CG's share negative
    ms, _, _ = alternate({"step": lambda: step1(s), "rest": lambda: step0(s)}, 15, 1)
    t_step, t_rest = 1e-3 * min(ms["step"]), 1e-3 * min(ms["rest"])

    res = {
        "case": "dam_break", "model": model, "dx": dx, "dt": case.dt,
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
    out = args.out or os.path.join(RESULTS, f"dam_break_{model}_{dx:g}_{cfg.preconditioner}.json")
    print(f"{'case':10s} {'model':5s} {'dx':>6s} {'N':>6s} {'dt':>8s} {'compile s':>9s} "
          f"{'ms/step':>8s} {'CG it':>6s} {'Mpart-steps/s':>13s} {'s/sim-s':>8s}")
    print(f"{'dam_break':10s} {model:5s} {dx:6g} {n:6d} {case.dt:8.1e} {compile_s:9.1f} "
          f"{ms_step:8.1f} {cg:6.1f} {res['particle_steps_per_s'] / 1e6:13.3f} "
          f"{res['s_per_simulated_s']:8.1f}")
    ph = res["phases_ms"]
    print(f"phases (ms, one step at the final state): {ph['single_step_jit']:.1f} = CG "
          f"{ph['cg']:.1f} + the rest {ph['step_without_cg']:.1f}; neighbour build "
          f"{ph['neighbour_build']:.2f}, {'packed' if cfg.ppe_pack else 'unpacked'} matvec {ph['matvec_packed']:.3f} "
          f"({cfg.preconditioner} preconditioner)")
    write_json(out, res, indent=2)
    return res


if __name__ == "__main__":
    main()
