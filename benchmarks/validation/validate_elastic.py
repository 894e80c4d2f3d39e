"""Validation of the elastic solid (no fluid) and the elastic-gate dam break.

Measures:
- cantilever refinement (``cantilever``): static tip deflection (mean over whole periods of the
  release from straight under gravity) and first frequency against Euler-Bernoulli (and the
  Timoshenko shear factor), relative errors, 5 / 10 (/ 20) particles across, L / T = 6 and 10;
- oscillating plate (``plate``, Gray et al. 2001): period against theory (s, relative error) and
  amplitude against linear theory (m), 4 / 5 / 8 / 10 across;
- Turek-Hron CSM3 (``csm3``: flag under gravity, 0.351 x 0.02 m, rho_s 1000, nu 0.4, mu 0.5 MPa,
  g 2 m/s^2): tip mean / amplitude (m) / frequency (Hz) of point A against the benchmark values
  (``turek_hron_2006_benchmark_values.csv``) and the reference trace (``turek_hron_2006_csm3_pointA.csv``);
- elastic gate (``gate``, Antoci et al. 2007, IP1): the free end's displacement curve (m) and peak.

    python benchmarks/validation/validate_elastic.py                     # everything but the finest runs
    python benchmarks/validation/validate_elastic.py --only csm3 --sweep csm3.solid_dx=0.004,0.0025
    python benchmarks/validation/validate_elastic.py --only gate --sweep gate.dx=0.0025

Runtime on the 2-core CPU: about 25 min for the default (estimate; the gate at dx 0.0025 alone took
9 min 14 s, measured 2026-12-14). ``--only`` picks parts; ``--sweep`` sets each part's list
(defaults cantilever.across=5,10 plate.across=4,5,8,10 csm3.solid_dx=0.004 gate.dx=0.0025).
Results of parts not rerun are kept from an existing results file.

Writes ``benchmarks/results/elastic/validate_elastic.json`` and the figures ``csm3.png``,
``elastic_gate.png`` (and ``csm3_<ds>.npz`` traces) into ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_sweep, parse_sweep, write_json  # noqa: E402

PARTS = ("cantilever", "plate", "csm3", "gate")
SWEEP = {"cantilever.across": [5, 10], "plate.across": [4, 5, 8, 10], "csm3.solid_dx": [0.004],
         "gate.dx": [0.0025]}


def _ref(name: str) -> str:
    import jaxmps.data

    return jaxmps.data.path(name)


def _run(case, t_end):
    from jaxmps.run import driver

    n = int(round(t_end / float(case.params.dt)))
    t0 = time.time()
    out = driver.rollout(case, case.params, n, chunk=100)
    out = {k: np.asarray(v) for k, v in out.items()}
    return out, time.time() - t0


def cantilever(results, across=(5, 10, 20), slender=(6, 10)):
    import jaxmps
    from jaxmps.analysis import signals
    from jaxmps.solid import beam

    rows = []
    for ratio in slender:
        L = 0.30
        T = L / ratio
        for n in across:
            case = jaxmps.make_case("cantilever", length=L, thickness=T, solid_dx=T / n,
                                    solid_cfl=0.5)
            E = float(case.params.E)
            th = beam.cantilever_theory(L, T, E, 0.3, 1000.0)
            out, wall = _run(case, 5.0 / th["frequency"])
            o = signals.oscillation(out["time"], out["tip_displacement"][:, 1])
            r = {"L_over_T": ratio, "across": n, "E": E, "n_solid": case.n_particles,
                 "n_sub": case.cfg.solid.n_sub, "wall_s": wall,
                 "deflection": -o["mean"], "deflection_EB": th["deflection"],
                 "deflection_err_EB": -o["mean"] / th["deflection"] - 1,
                 "deflection_err_timoshenko": -o["mean"] / (th["deflection"] * th["timoshenko_factor"]) - 1,
                 "frequency": o["frequency"], "frequency_EB": th["frequency"],
                 "frequency_err_EB": o["frequency"] / th["frequency"] - 1}
            rows.append(r)
            print(f"cantilever L/T={ratio} {n:3d} across: deflection {r['deflection_err_EB']:+.2%} "
                  f"(Timoshenko {r['deflection_err_timoshenko']:+.2%}), frequency "
                  f"{r['frequency_err_EB']:+.2%}  [{wall:.0f} s]", flush=True)
    results["cantilever"] = rows


def plate(results, across=(4, 5, 8, 10)):
    import jaxmps
    from jaxmps.analysis import signals

    rows = []
    for n in across:
        case = jaxmps.make_case("oscillating_plate", solid_dx=0.02 / n, solid_cfl=0.5)
        period = case.settings["theory_period"]
        out, wall = _run(case, 3 * period)
        o = signals.oscillation(out["time"], out["tip_displacement"][:, 1])
        r = {"across": n, "n_solid": case.n_particles, "period": 1 / o["frequency"],
             "period_theory": period, "period_err": 1 / o["frequency"] / period - 1,
             "amplitude": o["amplitude"], "amplitude_linear_theory": case.settings["theory_amplitude"],
             "wall_s": wall}
        rows.append(r)
        print(f"plate {n:3d} across: period {r['period']:.4f} s vs {period:.4f} s "
              f"({r['period_err']:+.2%}), amplitude {r['amplitude']:.4f} m  [{wall:.0f} s]", flush=True)
    results["oscillating_plate"] = rows


def _csm3_reference():
    t, ux, uy = [], [], []
    with open(_ref("turek_hron_2006_csm3_pointA.csv")) as f:
        for row in csv.reader(r for r in f if not r.startswith("#")):
            if row[0] == "time":
                continue
            t.append(float(row[0])), ux.append(float(row[1])), uy.append(float(row[2]))
    table = {}
    with open(_ref("turek_hron_2006_benchmark_values.csv")) as f:
        for row in csv.DictReader(r for r in f if not r.startswith("#")):
            if row["case"] == "CSM3":
                table[row["quantity"]] = {k: float(row[k]) for k in ("mean", "amplitude", "frequency_hz")}
    return np.array(t), np.array(ux), np.array(uy), table


def csm3(results, spacings=(0.004,), t_end=10.0, out_dir="."):
    """Turek-Hron CSM3: the flag's free length from the cylinder to point A, clamped at the
    cylinder (three columns), plane strain St Venant-Kirchhoff as in the benchmark."""
    import jaxmps
    from jaxmps.analysis import signals

    t_ref, ux_ref, uy_ref, table = _csm3_reference()
    rows, traces = [], {}
    for ds in spacings:
        mu, nu = 0.5e6, 0.4
        case = jaxmps.make_case("cantilever", length=0.351, thickness=0.02, solid_dx=ds,
                                E=2 * mu * (1 + nu), poisson=nu, rho_s=1000.0, gz=-2.0,
                                dt=0.005, solid_cfl=0.5)
        out, wall = _run(case, t_end)
        t, tip = out["time"], out["tip_displacement"]
        traces[ds] = (t, tip)
        r = {"solid_dx": ds, "across": int(round(0.02 / ds)), "n_solid": case.n_particles, "wall_s": wall}
        for comp, k in (("ux_A", 0), ("uy_A", 1)):
            o = signals.oscillation(t, tip[:, k])
            tb = table[comp]
            # Turek & Hron's definitions: mean = (max + min) / 2, amplitude = (max - min) / 2,
            # taken after the first period (the release transient)
            late = t > 1.0 / tb["frequency_hz"]
            ref_late = t_ref > 1.0 / tb["frequency_hz"]
            u, ur = tip[late, k], (ux_ref if k == 0 else uy_ref)[ref_late]
            mean, amp = 0.5 * (u.max() + u.min()), 0.5 * (u.max() - u.min())
            r[comp] = {"mean": mean, "amplitude": amp, "frequency": o["frequency"],
                       "ref_trace": {"mean": 0.5 * (ur.max() + ur.min()),
                                     "amplitude": 0.5 * (ur.max() - ur.min()),
                                     "frequency": signals.oscillation(t_ref, ur)["frequency"]},
                       "ref_table": tb,
                       "err_mean": mean / tb["mean"] - 1,
                       "err_amplitude": amp / tb["amplitude"] - 1,
                       "err_frequency": o["frequency"] / tb["frequency_hz"] - 1}
        np.savez(os.path.join(out_dir, f"csm3_{ds:g}.npz"), t=t, tip=tip)
        rows.append(r)
        print(f"CSM3 ds={ds}: uy mean {r['uy_A']['mean']*1e3:.2f} mm ({r['uy_A']['err_mean']:+.1%}), "
              f"amplitude {r['uy_A']['amplitude']*1e3:.2f} mm ({r['uy_A']['err_amplitude']:+.1%}), "
              f"f {r['uy_A']['frequency']:.4f} Hz ({r['uy_A']['err_frequency']:+.1%}); ux mean "
              f"{r['ux_A']['mean']*1e3:.2f} mm ({r['ux_A']['err_mean']:+.1%})  [{wall:.0f} s]", flush=True)
    results["csm3"] = rows
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for k, ax in enumerate(axes):
        ax.plot(t_ref, (ux_ref, uy_ref)[k], "k-", lw=1, label="Turek & Hron (FEATFLOW)")
        for ds, (t, tip) in traces.items():
            ax.plot(t, tip[:, k], "--", label=f"jaxmps, {int(round(0.02 / ds))} across")
        ax.set_ylabel(("u_x", "u_y")[k] + " of point A (m)")
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "csm3.png"), dpi=120)
    plt.close(fig)


def gate(results, spacings=(0.0025,), t_end=0.4, model="ip1", out_dir="."):
    import jaxmps

    rows = []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for dx in spacings:
        case = jaxmps.make_case("elastic_gate", dx=dx, model=model, solid_dx=0.001)
        out, wall = _run(case, t_end)
        ok = out["status"] == 0
        t, tip = out["time"][ok], out["tip_displacement"][ok]
        i = int(np.argmax(tip[:, 0]))
        rows.append({"dx": dx, "model": model, "n_particles": case.n_particles, "wall_s": wall,
                     "steps_ok": int(ok.sum()), "status_end": int(out["status"][-1]),
                     "tip_dx_peak": float(tip[i, 0]), "tip_dx_peak_time": float(t[i]),
                     "tip_dz_at_peak": float(tip[i, 1]),
                     "tip_dx_at": {f"{tt:.2f}": float(np.interp(tt, t, tip[:, 0]))
                                   for tt in (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4)}})
        print(f"gate dx={dx}: peak tip dx {tip[i, 0]*1e3:.1f} mm at {t[i]:.3f} s "
              f"({int(ok.sum())} steps ok)  [{wall:.0f} s]", flush=True)
        ax.plot(t, tip[:, 0], label=f"dx={dx} horizontal")
        ax.plot(t, tip[:, 1], "--", label=f"dx={dx} vertical")
    ax.set(xlabel="t (s)", ylabel="gate free-end displacement (m)", title="elastic gate (Antoci 2007)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "elastic_gate.png"), dpi=120)
    plt.close(fig)
    results["elastic_gate"] = rows


def main(argv=None):
    import jax

    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=",".join(PARTS), help="comma-separated parts: " + ", ".join(PARTS))
    add_sweep(ap, SWEEP)
    ap.add_argument("--out", default=os.path.join(RESULTS, "elastic"), help="results folder")
    args = ap.parse_args(argv)
    sweep = parse_sweep(args.sweep, SWEEP, allowed=SWEEP)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "validate_elastic.json")
    results = {}
    if os.path.exists(path):
        with open(path) as f:
            results = json.load(f)
    only = args.only.split(",")
    if "cantilever" in only:
        cantilever(results, tuple(int(v) for v in sweep["cantilever.across"]))
    if "plate" in only:
        plate(results, tuple(int(v) for v in sweep["plate.across"]))
    if "csm3" in only:
        csm3(results, tuple(float(v) for v in sweep["csm3.solid_dx"]), out_dir=args.out)
    if "gate" in only:
        gate(results, tuple(float(v) for v in sweep["gate.dx"]), out_dir=args.out)
    results["device"] = str(jax.devices()[0])
    write_json(path, results, default=float)


if __name__ == "__main__":
    main()
