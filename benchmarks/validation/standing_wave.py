"""Numerical damping of gravity waves: mode-1 sloshing (``standing_wave``) against linear theory.

A 0.4 m tank with h = 0.2 m is released from rest with the surface h + a cos(pi x / L) (a = 0.01 m).
Linear theory: a(t) = a cos(omega t), omega^2 = g k tanh(k h), T = 0.747 s; viscous decay at
nu = 1e-6 m^2/s is below 1 % per period. The ``mode`` probe reads the mode-1 amplitude from the fluid
volume. Measures, per variant: the first zero crossing over T/4, the period from the first two zero
crossings over T, the extremes after half a period (trough, -1 undamped) and one period (peak, +1)
over the initial amplitude, and a damped-mode fit (omega / theory, decay rate in 1/s). It is a quick
measure of the damping that also takes the solitary wave down (``solitary_wave.py``).

    python benchmarks/validation/standing_wave.py                                  # BP, IP1, IP2 at dx 0.01
    python benchmarks/validation/standing_wave.py --variants ip1 ip1:p_hat_weight=0 ip1:clamp_negative=false
    python benchmarks/validation/standing_wave.py --start velocity --set a=0.02 tank_width=2.01 --periods 2.2 \
        --variants ip1:grad_correction=1,p_art=0

Each variant is ``model[:key=value,key=value]`` (case keys) over the ``--set`` keys of every variant
(defaults dx=0.01 dt=1e-3 a=0.01; ``a`` is the initial amplitude, m). ``--start velocity`` starts
from the flat, unstrained lattice with the linear wave's velocity field at its zero crossing
(a(t) = a sin(omega t): the frequency without a strained start).

Runtime on the 2-core CPU: 15-45 s a variant (1,292 particles, 1.3 periods; measured 2026-12-17),
about 2 min for the default three.

Writes ``benchmarks/results/standing_wave_<tag>.json`` (and ``standing_wave_<tag>.png`` with ``--plot``).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps.analysis import waves  # noqa: E402
from jaxmps.core.state import Kind  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, commit, parse_variant, write_json  # noqa: E402

DEFAULTS = {"dx": 0.01, "dt": 1e-3, "a": 0.01}


def run_variant(spec: str, base: dict, periods: float, start: str = "rest") -> dict:
    """``start="rest"``: released from rest with the displaced (staircase) surface, a(t) =
    a cos(omega t). ``"velocity"``: the flat, unstrained lattice with the linear standing wave's
    velocity field at its zero crossing (:func:`jaxmps.analysis.waves.standing_wave_velocity`),
    a(t) = a sin(omega t): no staircase surface, and the lattice's rest state is the wave's mean.
    ``base``: the case keys of every variant (``a`` included), under the variant's own."""
    model, kw = parse_variant(spec)
    keys = {**base, **kw}
    a = float(keys.pop("a"))
    case = jaxmps.make_case("standing_wave", model=model, a=a if start == "rest" else 0.0, **keys)
    if start == "velocity":
        st, l0 = case.settings, case.cfg.l0
        fluid = np.asarray(case.state.kind) == Kind.FLUID
        v = waves.standing_wave_velocity(np.asarray(case.state.position), a, st["wave_k"],
                                         st["depth_built"], x0=0.5 * l0, z_bed=0.5 * l0)
        v = np.where(fluid[:, None], v, 0.0).astype(np.asarray(case.state.velocity).dtype)
        case = dataclasses.replace(case, state=case.state.replace(velocity=jnp.asarray(v)))
    T = case.settings["period"]
    t0 = time.perf_counter()
    failed = None
    try:
        run = jaxmps.simulate(case, t_end=periods * T, every=10**6, progress=False)
    except jaxmps.SimulationError as e:  # report up to the failing step, say so
        run, failed = e.run, str(e).splitlines()[0]
    wall = time.perf_counter() - t0
    t, m = run.probes["mode"]
    t = np.concatenate([[0.0], t])
    m = np.concatenate([[case.settings["a_built"]], m])
    res = waves.standing_wave_metrics(t, m, T) if start == "rest" else {
        "a0": a, **{k: float("nan") for k in ("first_zero", "period_ratio", "trough", "peak",
                                              "decay_per_period")}}
    fit = waves.damped_mode_fit(t, m, 2 * np.pi / T)
    return {"variant": spec, "model": model, "keys": kw, "period_theory": T, "start": start,
            "omega_fit_ratio": fit["omega_ratio"], "decay_rate_fit": fit["decay_rate"], "fit": fit,
            "n_particles": case.n_particles, "wall_s": wall, "failed": failed, **res,
            "t": t[:: max(1, len(t) // 400)].tolist(), "a": m[:: max(1, len(t) // 400)].tolist()}


def markdown(rows) -> str:
    out = ["| variant | first zero / (T/4) | period / T | trough (-1) | peak (+1) | fitted omega / theory "
           "| fitted decay (1/s) | note |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['variant']} | {r['first_zero']:.3f} | {r['period_ratio']:.3f} | "
                   f"{r['trough']:.3f} | {r['peak']:.3f} | {r['omega_fit_ratio']:.4f} | "
                   f"{r['decay_rate_fit']:.3f} | {r['failed'] or ''} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=["bp", "ip1", "ip2"], metavar="MODEL[:KEY=VALUE,...]",
                    help="the settings compared")
    add_set(ap, DEFAULTS, "standing_wave keys of every variant")
    ap.add_argument("--periods", type=float, default=1.3, help="simulated time, periods T")
    ap.add_argument("--start", choices=("rest", "velocity"), default="rest",
                    help="rest: displaced surface released from rest; velocity: flat lattice with "
                         "the linear wave's velocity field (the frequency without a strained start)")
    ap.add_argument("--tag", default="latest", help="results file tag")
    ap.add_argument("--plot", action="store_true", help="write standing_wave_<tag>.png")
    a = ap.parse_args(argv)
    base = case_keys(a, DEFAULTS)
    rows = []
    for spec in a.variants:
        r = run_variant(spec, base, a.periods, a.start)
        print(f"{spec}: trough {r['trough']:.3f}, peak {r['peak']:.3f}, period {r['period_ratio']:.3f}, "
              f"fitted omega / theory {r['omega_fit_ratio']:.4f} "
              f"({r['wall_s']:.0f} s){' FAILED: ' + r['failed'] if r['failed'] else ''}", flush=True)
        rows.append(r)
    print(markdown(rows))
    out = os.path.join(RESULTS, f"standing_wave_{a.tag}.json")
    write_json(out, {"dx": base["dx"], "dt": base["dt"], "a": base["a"], "periods": a.periods, "start": a.start,
                     "commit": commit(),
                     "jax": jax.__version__, "device": str(jax.devices()[0]),
                     "platform": platform.platform(), "dtype": "float64", "rows": rows})
    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 3.5))
        T = rows[0]["period_theory"]
        tt = np.linspace(0, a.periods * T, 400)
        ax.plot(tt / T, np.cos(2 * np.pi * tt / T), "k--", lw=1, label="linear theory")
        for r in rows:
            ax.plot(np.asarray(r["t"]) / T, np.asarray(r["a"]) / r["a0"], lw=1, label=r["variant"])
        ax.set_xlabel("t / T")
        ax.set_ylabel("mode amplitude / a(0)")
        ax.legend(fontsize=7)
        path = os.path.join(RESULTS, f"standing_wave_{a.tag}.png")
        fig.savefig(path, dpi=120, bbox_inches="tight")
        print("figure", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
