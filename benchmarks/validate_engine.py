"""Validation of the BP engine: hydrostatic tank and dam-break surge front.

    python benchmarks/validate_engine.py [--dx 0.02 0.01] [--model bp]

Prints, and writes to ``benchmarks/results/validate_engine.json``:
- hydrostatic tank (dx = 0.02): time-averaged bottom pressure over 1-2 s against rho g H and
  against rho g (H + l0/2) (the probe, the first floor wall layer, sits l0/2 below the fluid's
  floor face), and the fluctuation (standard deviation) in units of rho g H;
- dam break at each dx: time to reach each surge-front position of Koshizuka & Oka (1996)
  (their computed MPS front, T = t sqrt(2g/L), Z = z/L) and the relative difference, the arrival
  time at the far wall, particles conserved / left in the tank, CG iterations and ms per step.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REF = os.path.join(HERE, "..", "..", "shared", "reference", "koshizuka_oka_1996_surge_mps.csv")
RHO, G = 1000.0, 9.81


def hydrostatic(model: str, dx: float) -> dict:
    import jaxmps
    from jaxmps.state import Kind

    case = jaxmps.make_case("hydrostatic", dx=dx, model=model)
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


def dam_break(model: str, dx: float) -> dict:
    import jaxmps
    from jaxmps.state import Kind

    lines = [ln for ln in open(REF) if not ln.startswith("#")]
    ref = np.loadtxt(lines[1:], delimiter=",")
    case = jaxmps.make_case("dam_break", dx=dx, model=model)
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
    ap.add_argument("--dx", type=float, nargs="+", default=[0.02, 0.01])
    ap.add_argument("--model", default="bp")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "validate_engine.json"))
    args = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    res = {"hydrostatic": hydrostatic(args.model, 0.02),
           "dam_break": [dam_break(args.model, dx) for dx in args.dx]}
    h = res["hydrostatic"]
    print(f"hydrostatic dx=0.02 {args.model}: mean/(rho g H) = {h['mean_over_rhogH']:.4f}, "
          f"mean/(rho g (H + l0/2)) = {h['mean_over_rhog_H_half_l0']:.4f}, "
          f"std/(rho g H) = {h['std_over_rhogH']:.3f}, floor patch mean/(rho g (H + l0/2)) = "
          f"{h['floor_patch_over_rhog_H_half_l0']:.4f}")
    for d in res["dam_break"]:
        print(f"dam break dx={d['dx']} dt={d['dt']:g}: front time vs Koshizuka-Oka 1996 mean |dT|/T "
              f"= {100 * d['rel_dT_mean_abs']:.1f} % (max {100 * d['rel_dT_max_abs']:.1f} %), far wall at "
              f"{d['arrival_far_wall_s']} s (K&O {d['arrival_far_wall_ko_s']:.3f} s); fluid in tank "
              f"{d['fluid_in_tank_at_0.5s']}/{d['fluid_particles']}; {d['ms_per_step']:.1f} ms/step, "
              f"CG {d['cg_iterations_mean']:.1f} it/step, Courant max {d['courant_max']:.2f}")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=2)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
