"""Cost per member-step of a vmapped ensemble (``jaxmps.ensemble``) against one ``simulate`` run.

Measures: ms per step of ``jaxmps.simulate`` (one run) and of ``ensemble`` with B members over
IP1's a0 (0.05-0.1), ms per member-step and its ratio to the single run (x one run), CG iterations
per step; each timed call follows a compiling call of the same length, in one process. No external
reference: the single run is the baseline. ``--unshared`` also times the ensemble compiled without
the named batch axis (every member rebuilds its neighbour table at every step: the behaviour before
``StaticConfig.batch_axis``), a same-process before/after.

    python benchmarks/perf/bench_ensemble.py --sizes 1 4 --unshared
    python benchmarks/perf/bench_ensemble.py --case hydrostatic --set model=ip1 dx=0.02 --sizes 12

Runtime on the 2-core CPU: about 1 min for the default (hydrostatic tank, 968 particles, 400 steps,
sizes 1 and 4; 3.5-4.5 ms per member-step, measured 2026-12-15), about 2 min with ``--unshared``.
``--set`` takes any key of ``--case`` (defaults model=ip1 dx=0.02).

Writes ``benchmarks/results/ensemble.json``.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, commit, write_json  # noqa: E402

DEFAULTS = {"model": "ip1", "dx": 0.02}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="hydrostatic", help="case name (jaxmps cases)")
    add_set(ap, DEFAULTS)
    ap.add_argument("--steps", type=int, default=400, help="steps per run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 4], help="ensemble sizes B")
    ap.add_argument("--unshared", action="store_true",
                    help="also time the ensemble without the shared rebuild decision")
    ap.add_argument("--out", default=os.path.join(RESULTS, "ensemble.json"), help="JSON path")
    a = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import jaxmps
    from jaxmps.run import ensemble as ens
    from jaxmps.run.driver import rollout_static

    keys = case_keys(a, DEFAULTS)
    case = jaxmps.make_case(a.case, **keys)
    n = a.steps
    jaxmps.simulate(case, t_end=n * case.dt, every=10**6)  # compile
    t0 = time.perf_counter()
    run = jaxmps.simulate(case, t_end=n * case.dt, every=10**6)
    single = (time.perf_counter() - t0) / n * 1e3
    rows = [{"variant": "simulate", "members": 1, "ms_per_step": single,
             "ms_per_member_step": single, "vs_single": 1.0,
             "cg_iterations": float(np.mean(run.diagnostics["cg_iterations"]))}]

    def f(state, p):  # the ensemble as compiled before batch_axis existed
        return rollout_static(case.cfg, case.probes, state, p, n, chunk=50,
                              checkpoint=False)  # as ensemble() compiles it

    unshared_fn = jax.jit(jax.vmap(f, in_axes=(None, 0)))

    def unshared(batch):
        return unshared_fn(case.state, batch)

    variants = [("ensemble", lambda b: ens.ensemble(case, b, n))]
    if a.unshared:
        variants.append(("ensemble, unshared rebuild", unshared))
    for b in a.sizes:
        batch, _ = ens.grid(case.params, a0=list(np.linspace(0.05, 0.1, b)))
        for name, fn in variants:
            jax.block_until_ready(fn(batch))  # compile
            t0 = time.perf_counter()
            out = jax.block_until_ready(fn(batch))
            ms = (time.perf_counter() - t0) / n * 1e3
            rows.append({"variant": name, "members": b, "ms_per_step": ms,
                         "ms_per_member_step": ms / b, "vs_single": ms / b / single,
                         "cg_iterations": float(jnp.mean(out["cg_iterations"]))})
    print(f"\n{a.case}, {keys['model']}, dx {keys['dx']}, N = {case.n_particles:,}, {n} steps")
    print("| variant | members | ms/step | ms per member-step | × one run | CG it/step |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['members']} | {r['ms_per_step']:.2f} | "
              f"{r['ms_per_member_step']:.2f} | {r['vs_single']:.2f} | {r['cg_iterations']:.1f} |")
    res = {"case": a.case, "model": keys["model"], "dx": keys["dx"], "steps": n,
           "particles": case.n_particles, "device": str(jax.devices()[0]),
           "jax": jax.__version__, "python": platform.python_version(), "dtype": "float64",
           "commit": commit(), "rows": rows}
    write_json(a.out, res)


if __name__ == "__main__":
    main()
