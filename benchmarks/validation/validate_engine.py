"""Validation of the engine (default BP): the hydrostatic tank against rho g H, and the dam-break
surge front against Koshizuka & Oka (1996).

Measures:
- hydrostatic tank (dx = 0.02, 2 s): the time-averaged bottom pressure over 1-2 s over rho g H and
  over rho g (H + l0/2) (the probe, the first floor wall layer, sits l0/2 below the fluid's floor
  face), its fluctuation (standard deviation / rho g H), and the floor patch's mean;
- dam break at each dx (``--sweep dx=0.02,0.01``, 0.5 s): the time to reach each surge-front position
  of Koshizuka & Oka (1996) (their computed MPS front, T = t sqrt(2g/L), Z = z/L; data
  ``koshizuka_oka_1996_surge_mps.csv``), its relative difference (mean and max |dT|/T), the arrival
  time at the far wall (s) against theirs, particles conserved / left in the tank, CG iterations and
  ms per step.

    python benchmarks/validation/validate_engine.py
    python benchmarks/validation/validate_engine.py --set model=ip1 --sweep dx=0.02

Runtime on the 2-core CPU: about 2 min for the default (estimate: the dx 0.01 dam break, 1,000 steps,
is most of it). ``--set`` keys (default model=bp) go to every run; dx is the sweep's (the tank's 0.02).

Writes ``benchmarks/results/validate_engine.json``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, add_sweep, case_keys, parse_sweep, write_json  # noqa: E402

REF = "koshizuka_oka_1996_surge_mps.csv"  # jaxmps.data
RHO = 1000.0
DEFAULTS = {"model": "bp"}
SWEEP = {"dx": [0.02, 0.01]}


def hydrostatic(keys: dict, dx: float) -> dict:
    import jaxmps
    from jaxmps.core.constants import G
    from jaxmps.core.state import Kind

    case = jaxmps.make_case("hydrostatic", **{**keys, "dx": dx})
    model = keys["model"]
    t0 = time.perf_counter()
    run = jaxmps.simulate(case, t_end=2.0, every=500)
    t, p = run.probes["bottom_pressure"]
    _, floor = run.probes["floor_pressure"]
    fluid = np.asarray(case.state.kind) == Kind.FLUID
    H = float(np.asarray(case.state.position)[fluid, 1].max())
    late = t > 1.0
    return {
        "dx": dx, "model": model, "H": H, "wall_s": time.perf_counter() - t0,
        "mean_over_rhogH": float(p[late].mean() / (RHO * G * H)),
        "mean_over_rhog_H_half_l0": float(p[late].mean() / (RHO * G * (H + dx / 2))),
        "std_over_rhogH": float(p[late].std() / (RHO * G * H)),
        # the middle half of the floor averaged: BP's single particle is a noisier sample
        "floor_patch_over_rhog_H_half_l0": float(
            floor[late].mean() / (RHO * G * (H + dx / 2))),
        "probe": run.probe_info["bottom_pressure"]["description"],
    }


def dam_break(keys: dict, dx: float) -> dict:
    import jaxmps
    import jaxmps.data
    from jaxmps.core.constants import G
    from jaxmps.core.state import Kind

    with open(jaxmps.data.path(REF)) as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    ref = np.loadtxt(lines[1:], delimiter=",")
    case = jaxmps.make_case("dam_break", **{**keys, "dx": dx})
    model = keys["model"]
    t0 = time.perf_counter()
    run = jaxmps.simulate(case, t_end=0.5, every=100)
    wall = time.perf_counter() - t0
    t, f = run.probes["front"]
    L = 0.4
    T = t * np.sqrt(2 * G / L)
    Z = np.maximum.accumulate(f / L)
    usable = (ref[:, 1] > 1.1) & (ref[:, 1] < (1.0 - 1.5 * dx) / L)
    T_sim = np.interp(ref[usable, 1], Z, T)
    rel = (T_sim - ref[usable, 0]) / ref[usable, 0]
    far = 1.0 - dx
    arrive = float(t[np.argmax(f >= far - 1e-9)]) if np.any(f >= far - 1e-9) else None
    ref_arrive = float(np.interp(far / L, ref[:, 1], ref[:, 0]) / np.sqrt(2 * G / L))
    s = run.state
    kind = np.asarray(s.kind)
    x = np.asarray(s.position)[(kind == Kind.FLUID) & np.asarray(s.active)]
    in_tank = int(np.sum((x[:, 0] > 0) & (x[:, 0] < 1.0) & (x[:, 1] > 0)))
    return {
        "dx": dx, "model": model, "dt": case.dt, "wall_s": wall,
        "ms_per_step": run.summary["ms_per_step"],
        "cg_iterations_mean": run.summary["cg_iterations_mean"],
        "courant_max": run.summary["courant_max"],
        "fluid_particles": int(np.sum(kind == Kind.FLUID)), "fluid_in_tank_at_0.5s": in_tank,
        "removed": run.summary["removed_particles"],
        "Z_ref": ref[usable, 1].tolist(), "T_ref": ref[usable, 0].tolist(),
        "T_sim": T_sim.tolist(), "rel_dT_mean_abs": float(np.mean(np.abs(rel))),
        "rel_dT_max_abs": float(np.max(np.abs(rel))),
        "arrival_far_wall_s": arrive, "arrival_far_wall_ko_s": ref_arrive,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "keys of every run")
    add_sweep(ap, SWEEP)
    ap.add_argument("--out", default=os.path.join(RESULTS, "validate_engine.json"), help="JSON path")
    args = ap.parse_args(argv)
    keys = case_keys(args, DEFAULTS)
    import jax

    jax.config.update("jax_enable_x64", True)
    res = {"hydrostatic": hydrostatic(keys, 0.02),
           "dam_break": [dam_break(keys, dx) for dx in parse_sweep(args.sweep, SWEEP, allowed=SWEEP)["dx"]]}
    h = res["hydrostatic"]
    print(f"hydrostatic dx=0.02 {keys['model']}: mean/(rho g H) = {h['mean_over_rhogH']:.4f}, "
          f"mean/(rho g (H + l0/2)) = {h['mean_over_rhog_H_half_l0']:.4f}, "
          f"std/(rho g H) = {h['std_over_rhogH']:.3f}, floor patch mean/(rho g (H + l0/2)) = "
          f"{h['floor_patch_over_rhog_H_half_l0']:.4f}")
    for d in res["dam_break"]:
        print(f"dam break dx={d['dx']} dt={d['dt']:g}: front time vs Koshizuka-Oka 1996 mean |dT|/T "
              f"= {100 * d['rel_dT_mean_abs']:.1f} % (max {100 * d['rel_dT_max_abs']:.1f} %), far wall at "
              f"{d['arrival_far_wall_s']} s (K&O {d['arrival_far_wall_ko_s']:.3f} s); fluid in tank "
              f"{d['fluid_in_tank_at_0.5s']}/{d['fluid_particles']}; {d['ms_per_step']:.1f} ms/step, "
              f"CG {d['cg_iterations_mean']:.1f} it/step, Courant max {d['courant_max']:.2f}")
    write_json(args.out, res, indent=2)


if __name__ == "__main__":
    main()
