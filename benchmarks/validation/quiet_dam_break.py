"""The study's dam break with each pressure model: how rough the wall pressure is, and how the
surge front and the time step fare, realisation by realisation.

The study's case (``dam_break``: a 0.4 x 0.8 m column in a 1.0 m tank, the wall probe at z = 0.02 m)
run for 1 s at spacing ``--dx`` with the case's time step times each ``--dt-factors`` entry (three
single realisations: a chaotic flow's roughness differs from run to run). Per run:

- roughness: the standard deviation of the wall pressure minus its 0.05 s moving average over
  0.5-1.0 s (Pa; :func:`jaxmps.analysis.signals.roughness`), and its ratio to BP's mean roughness
  over the same time steps (BP is always run: the ratio's denominator);
- the surge front against Koshizuka & Oka's MPS calculation (1996) and Martin & Moyce's experiment
  (1952, the same n^2 = 2 column): the mean relative error of the time at which the front passes
  each reference Z = z/L (its monotone envelope), up to 1.5 dx before the far wall;
- the largest Courant number after the impact (t > 0.3 s), CG iterations per step and ms per step
  (the run's wall time over its steps; compilation excluded by a warm-up step).

    python benchmarks/validation/quiet_dam_break.py --dx 0.02 --variants qmps ip1 ip2
    python benchmarks/validation/quiet_dam_break.py --dx 0.01 --variants qmps
    python benchmarks/validation/quiet_dam_break.py --dx 0.01 --dt 1e-3 --dt-factors 1 --variants qmps

Runtime on the 2-core CPU: about 30 s a run at dx 0.02, 3-4 min at dx 0.01.
Writes ``benchmarks/results/quiet_dam_break_<tag>.json``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps.analysis import signals  # noqa: E402
from jaxmps.validation.flows import KOSHIZUKA_OKA, MARTIN_MOYCE, front_time_errors  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, commit, parse_variant, write_json  # noqa: E402

WINDOW = (0.5, 1.0)  # s, the roughness window (the plateau after the impact)


def measure(spec: str, dx: float, dt_factor: float, dt: float | None) -> dict:
    model, kw = parse_variant(spec)
    base = jaxmps.make_case("dam_break", model=model, dx=dx, **kw)
    step = (dt if dt is not None else base.dt) * dt_factor
    case = jaxmps.make_case("dam_break", model=model, dx=dx, **{**kw, "dt": step})
    failed = None
    t0 = time.perf_counter()
    try:
        run = jaxmps.simulate(case, t_end=1.0, every=10**6, keep_frames=False)
    except jaxmps.SimulationError as e:
        run, failed = e.run, str(e).splitlines()[0]
    wall = time.perf_counter() - t0
    t, p = (np.asarray(a, float) for a in run.probes["wall_pressure"])
    tf, f = (np.asarray(a, float) for a in run.probes["front"])
    diag = run.diagnostics
    courant = np.asarray(diag["courant"])
    td = (np.arange(len(courant)) + 1) * step  # one record per step
    out = {"variant": spec, "model": model, "keys": kw, "dx": dx, "dt": step, "dt_factor": dt_factor,
           "n_particles": case.n_particles, "failed": failed, "t_reached": float(t[-1]) if len(t) else 0.0,
           "wall_s": wall, "ms_per_step": 1e3 * wall / max(1, len(t)),
           "cg_iterations_mean": float(np.mean(diag["cg_iterations"])),
           "courant_max_after_impact": float(np.max(courant[td > 0.3]))
           if np.any(td > 0.3) else None,
           **{key: float(np.mean(front_time_errors(
               tf, f, case.settings["column_width"], case.settings["tank_width"], dx,
               reached_only=True, reference=ref))) if len(tf) else None
              for key, ref in (("front_time_mean_error", KOSHIZUKA_OKA),
                               ("front_time_mean_error_experiment", MARTIN_MOYCE))}}
    if failed is None:
        out["roughness_pa"] = signals.roughness(t, p, *WINDOW)
        out["plateau_mean_pa"] = float(p[(t >= WINDOW[0]) & (t <= WINDOW[1])].mean())
    keep = max(1, len(t) // 2000)
    out["t"], out["p"] = t[::keep].tolist(), p[::keep].tolist()
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=["qmps", "ip1", "ip2"])
    ap.add_argument("--dx", type=float, default=0.02)
    ap.add_argument("--dt", type=float, default=None, help="base time step, s (default: the case's)")
    ap.add_argument("--dt-factors", nargs="+", type=float, default=[0.99, 1.0, 1.01])
    ap.add_argument("--tag", default="default")
    args = ap.parse_args(argv)
    runs = []
    for spec in ["bp", *[v for v in args.variants if v != "bp"]]:
        for fac in args.dt_factors:
            r = measure(spec, args.dx, fac, args.dt)
            runs.append(r)
            print(f"{spec} dt x{fac:g}: roughness {r.get('roughness_pa', float('nan')):.1f} Pa, front error "
                  f"{r['front_time_mean_error']:.3f} (experiment "
                  f"{r['front_time_mean_error_experiment']:.3f}), Courant max {r['courant_max_after_impact']}, "
                  f"{r['ms_per_step']:.1f} ms/step{'  FAILED: ' + r['failed'] if r['failed'] else ''}",
                  flush=True)
    bp = [r["roughness_pa"] for r in runs if r["model"] == "bp" and "roughness_pa" in r]
    ref = float(np.mean(bp)) if bp else float("nan")
    print("| variant | dt (s) | roughness (Pa) | / BP | front error K&O / Martin & Moyce "
          "| max Courant t > 0.3 s | ms/step |")
    print("|---|---|---|---|---|---|---|")
    for r in runs:
        r["roughness_over_bp"] = r.get("roughness_pa", float("nan")) / ref
        print(f"| {r['variant']} | {r['dt']:.4g} | {r.get('roughness_pa', float('nan')):.1f} | "
              f"{r['roughness_over_bp']:.3f} | {r['front_time_mean_error']:.3f} / "
              f"{r['front_time_mean_error_experiment']:.3f} | "
              f"{r['courant_max_after_impact']} | {r['ms_per_step']:.1f} |")
    write_json(os.path.join(RESULTS, f"quiet_dam_break_{args.tag}.json"),
               {"commit": commit(), "dx": args.dx, "bp_roughness_mean_pa": ref, "runs": runs})


if __name__ == "__main__":
    main()
