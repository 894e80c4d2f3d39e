"""Velocity noise of still water: how far from rest each variant drifts in a closed tank, and the
noise a held paddle's flume puts under a wave gauge.

The ``standing_wave`` tank with ``a = 0``: 0.4 m wide, h = 0.2 m, walls 0.4 m high, dx 0.01 (800
fluid particles), released at rest on the lattice. The exact answer is u = 0, so the rms fluid speed
(mm/s) is the scheme's noise. Measures, per variant: the rms speed of the top three rows at t = 0
(the free surface) and of the rest (the bulk), sampled every 0.05 s and reported at 0.2, 0.5, 1 and
2 s; the time the bulk first exceeds 1 mm/s and 10 mm/s; the e-folding rate of the whole fluid's rms
over 0.1-0.25 s (1/s); and the two fluid columns beside each wall over the rest at 0.1 s.

    python benchmarks/validation/still_water.py                                   # IP1 and IP2, corrected
    python benchmarks/validation/still_water.py --variants ip1:grad_correction=1,p_art=0 \
        ip1:grad_correction=1,p_art=0,a0=0.3
    python benchmarks/validation/still_water.py --damp 60 --t-end 0.6 --variants ip1:grad_correction=1,p_art=0
    python benchmarks/validation/still_water.py --flume 6.0 --tag flume6_rg25 \
        --variants ip1:grad_correction=1,p_art=10,re_grad=2.5
    python benchmarks/validation/still_water.py --read benchmarks/results/still_water_flume_flume6_rg25.json

Each variant is ``model[:key=value,key=value]`` (case keys) over the ``--set`` keys of every variant
(defaults dx=0.01 dt=1e-3). ``--damp GAMMA`` multiplies every fluid velocity by exp(-GAMMA dt) after
each step: a mode x'' = s^2 x then grows at -GAMMA/2 + sqrt(GAMMA^2/4 + s^2), slower but still
growing, so the damped rate measures s (:func:`run_damped`). ``--flume L`` runs the ``solitary_wave``
flume of length L instead, with the paddle held (the ``stroke`` law with A = 0.1 mm), for 3.6 s: the
volume gauge at 2 m (max |eta| per 0.2 s of the 0.05 s average, mm; rms after 1.2 s), what that
noise does to the crest and fitted-height readings of the five target heights
(:func:`jaxmps.analysis.waves.noise_bias`, a piece every 10 ms from 1.2 s on; ``--theory``: Rayleigh's
wave, the default law's, or Boussinesq's), and the record in the window each crest would occupy at
2 m (:func:`crest_windows`). ``--read JSON`` prints those tables again from a saved result.

Runtime on the 2-core CPU: 12-36 s a variant in the tank (measured 2026-12-17), about 1.5 min for the
default three; ``--flume 6.0`` about 7 min a variant.

Writes ``benchmarks/results/still_water_<tag>.json`` (``still_water_damped_<tag>.json`` with
``--damp``, ``still_water_flume_<tag>.json`` with ``--flume``).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import jaxmps  # noqa: E402
from jaxmps.analysis import waves  # noqa: E402
from jaxmps.core.state import Kind  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, case_keys, commit, parse_variant, write_json  # noqa: E402

REPORT_AT = (0.2, 0.5, 1.0, 2.0)  # s
GROWTH = (0.1, 0.25)  # s, the window of the noise's exponential growth (tank, dx 0.01)
HEIGHTS = (0.02, 0.035, 0.05, 0.06, 0.07)  # m, the target solitary waves
DEFAULTS = {"dx": 0.01, "dt": 1e-3}


def run_variant(spec: str, base: dict, t_end: float) -> dict:
    model, kw = parse_variant(spec)
    case = jaxmps.make_case("standing_wave", model=model, **{**base, "a": 0.0, **kw})
    fluid = np.asarray(case.state.kind) == Kind.FLUID
    x0, z0 = np.asarray(case.state.position)[fluid].T
    l0 = case.cfg.l0
    top = z0 > z0.max() - 2.5 * l0  # the three rows under the free surface
    walls = (x0 < x0.min() + 1.5 * l0) | (x0 > x0.max() - 1.5 * l0)  # two columns beside each wall
    every = max(1, int(round(0.05 / float(case.params.dt))))
    t0 = time.perf_counter()
    failed = None
    try:
        run = jaxmps.simulate(case, t_end=t_end, every=every, progress=False)
    except jaxmps.SimulationError as e:  # report up to the failing step, say so
        run, failed = e.run, str(e).splitlines()[0]
    wall = time.perf_counter() - t0
    t = np.asarray(run.frames["time"])
    speed = np.linalg.norm(np.asarray(run.frames["velocity"])[:, fluid], axis=-1)

    def rms(mask):
        """(frames,) rms speed of the fluid particles in ``mask``, m/s."""
        return np.sqrt(np.mean(speed[:, mask] ** 2, axis=1))

    u_top, u_bulk, u_all = rms(top), rms(~top), rms(np.ones_like(top))

    def at(u, ts):
        i = int(np.argmin(np.abs(t - ts)))
        return float(u[i]) if abs(t[i] - ts) < 0.03 else float("nan")

    def first(u, level):
        hit = np.flatnonzero(u > level)
        return float(t[hit[0]]) if len(hit) else float("nan")

    return {"variant": spec, "model": model, "keys": kw, "n_particles": case.n_particles,
            "wall_s": wall, "failed": failed,
            "u_top": {str(s): at(u_top, s) for s in REPORT_AT},
            "u_bulk": {str(s): at(u_bulk, s) for s in REPORT_AT},
            "bulk_1mm_s_at": first(u_bulk, 1e-3), "bulk_10mm_s_at": first(u_bulk, 1e-2),
            # e-folding rate of the whole fluid's rms speed over its exponential phase
            "growth_per_s": float(np.log(at(u_all, GROWTH[1]) / at(u_all, GROWTH[0]))
                                  / (GROWTH[1] - GROWTH[0])),
            # where it starts: the two fluid columns beside each wall against the rest, at 0.1 s
            "wall_columns_over_rest": at(rms(walls) / rms(~walls), GROWTH[0]),
            "t": t.tolist(), "u_top_trace": u_top.tolist(), "u_bulk_trace": u_bulk.tolist()}


def run_damped(spec: str, gamma: float, base: dict, t_end: float) -> dict:
    """The tank with every fluid velocity multiplied by exp(-gamma dt) after each step.

    A test of the noise's nature: velocity damping slows an inertial mode x'' = s^2 x to the rate
    -gamma/2 + sqrt(gamma^2/4 + s^2) (~ s^2/gamma for gamma >> s), so the damped rate gives s; an
    instability of the positions' step-to-step map would not slow at all. Stepped by
    :func:`jaxmps.analysis.stability.damped_chunk` 50 steps at a time (no probes, no run file). Returns the
    whole fluid's rms and max speed every 50 steps and the e-folding rate of the rms from 0.2 s to
    t_end.
    """
    import jax.numpy as jnp

    from jaxmps.analysis import stability
    from jaxmps.core.state import status_message

    model, kw = parse_variant(spec)
    case = jaxmps.make_case("standing_wave", model=model, **{**base, "a": 0.0, **kw})
    prm = case.params
    fluid = np.asarray(case.state.kind) == Kind.FLUID
    fifty = stability.damped_chunk(case.cfg, 50)
    keep, f = jnp.exp(-gamma * prm.dt), jnp.asarray(fluid)[:, None]

    s, t, rms, peak = case.state, [], [], []
    for k in range(int(round(t_end / (50 * float(prm.dt))))):
        s = fifty(s, prm, keep, f)
        speed = np.linalg.norm(np.asarray(s.velocity)[fluid], axis=1)
        t.append((k + 1) * 50 * float(prm.dt))
        rms.append(float(np.sqrt(np.mean(speed ** 2))))
        peak.append(float(speed.max()))
    if int(s.status):
        bits = int(s.status)
        raise jaxmps.SimulationError(
            f"{spec} damped at {gamma:g}/s stopped: {status_message(bits)}",
            int(s.step), float(s.time), bits)
    t, rms = np.asarray(t), np.asarray(rms)
    i0 = int(np.argmin(np.abs(t - 0.2)))
    return {"variant": spec, "gamma": gamma, "t": t.tolist(), "rms": rms.tolist(), "max": peak,
            "growth_per_s": float(np.log(rms[-1] / rms[i0]) / (t[-1] - t[i0]))}


def run_flume(spec: str, length: float, base: dict, t_end: float = 3.6,
              theory: str = "rayleigh") -> dict:
    """The flume with the paddle held: the 2 m volume gauge and its effect on wave readings of
    the solitary wave of ``theory`` (the default ``rayleigh`` law's)."""
    model, kw = parse_variant(spec)
    case = jaxmps.make_case("solitary_wave", model=model, **{
        **base, "paddle_law": "stroke", "A": 1e-4, "t0": 1.0, "flume_length": length,
        "gauges": (1.0,), **kw})
    t0 = time.perf_counter()
    run = jaxmps.simulate(case, t_end=t_end, every=10**6, progress=False)
    wall = time.perf_counter() - t0
    t, eta = (np.asarray(a) for a in run.probes["volume_WH"])
    sm = waves.smooth(t, eta, 0.05)
    windows = [float(np.max(np.abs(sm[(t >= a) & (t < a + 0.2)]))) for a in np.arange(0, t_end - 1e-9, 0.2)]
    h = case.settings["depth_built"]
    bias = {str(H): waves.noise_bias(t, eta, H, h, t_from=1.2, every=0.01, theory=theory)
            for H in HEIGHTS}
    keep = max(1, len(t) // 2000)
    return {"variant": spec, "model": model, "keys": kw, "flume_length": length,
            "n_particles": case.n_particles, "wall_s": wall, "theory": theory, "depth": h,
            "max_abs_eta_per_0.2s": windows,
            "rms_after_1.2s": float(np.std(eta[t > 1.2])), "noise_bias": bias,
            "t": t[::keep].tolist(), "eta": eta[::keep].tolist()}


def crest_windows(t, eta, h: float, theory: str = "rayleigh") -> dict:
    """The held-paddle gauge record in the window each target wave's crest would occupy at 2 m
    (|t - t_c| < tau, t_c = :func:`jaxmps.analysis.waves.crest_time` of the law's theory), read by
    :func:`jaxmps.analysis.waves.noise_windows` as ``noise_crest`` / ``noise_ahead`` read the wave runs:
    its rms, the rms of its fast part, and its rms 5 to 3 tau earlier. m, per height; t in s,
    eta in m, h in m."""
    from jaxmps.core.constants import G
    from jaxmps.motion.paddles import solitary_constants

    out = {}
    for H in HEIGHTS:
        k, c, _, _ = solitary_constants(H, h, G, theory)
        tc = waves.crest_time(2.0, H, h, theory=theory)
        w = waves.noise_windows(t, eta, tc, 1.0 / (k * c))
        out[str(H)] = {"crest_time": tc, "rms": w["crest"], "fast": w["crest_fast"], "earlier": w["ahead"]}
    return out


def flume_markdown(r) -> str:
    out = [f"{r['variant']}, {r['flume_length']:g} m flume, 2 m volume gauge: max |eta| per 0.2 s "
           + " ".join(f"{1e3 * v:.2f}" for v in r["max_abs_eta_per_0.2s"])
           + f" mm; rms after 1.2 s {1e3 * r['rms_after_1.2s']:.2f} mm",
           "| H (m) | pieces | crest with noise: mean (range) | fitted with noise: mean (range) "
           "| pieces off by > 5 %: crest, fitted |",
           "|---|---|---|---|---|"]
    for H, b in r["noise_bias"].items():
        out.append(f"| {float(H):.3f} | {b['pieces']} | {100 * b['crest_mean']:+.1f} % "
                   f"({100 * b['crest_min']:+.1f} … {100 * b['crest_max']:+.1f}) | "
                   f"{100 * b['fit_mean']:+.1f} % ({100 * b['fit_min']:+.1f} … {100 * b['fit_max']:+.1f}) | "
                   f"{100 * b.get('crest_miss', float('nan')):.0f} %, {100 * b.get('fit_miss', float('nan')):.0f} % |")
    cw = crest_windows(r["t"], r["eta"], r.get("depth", 0.2), r.get("theory", "boussinesq"))
    out += ["", "| H (m) | crest at 2 m (s) | record across the crest's window: rms / fast part | 5-3 tau earlier |",
            "|---|---|---|---|"]
    out += [f"| {float(H):.3f} | {w['crest_time']:.2f} | {1e3 * w['rms']:.2f} / {1e3 * w['fast']:.2f} mm | "
            f"{1e3 * w['earlier']:.2f} mm |" for H, w in cw.items()]
    return "\n".join(out)


def markdown(rows) -> str:
    head = " / ".join(f"{s:g}" for s in REPORT_AT) + " s"
    out = [f"| variant | surface rows rms speed (mm/s) at {head} | bulk at {head} | "
           f"bulk > 1 / 10 mm/s at (s) | growth (1/s) | wall columns / rest at {GROWTH[0]:g} s | note |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        top = " / ".join(f"{1e3 * r['u_top'][str(s)]:.1f}" for s in REPORT_AT)
        bulk = " / ".join(f"{1e3 * r['u_bulk'][str(s)]:.1f}" for s in REPORT_AT)
        out.append(f"| {r['variant']} | {top} | {bulk} | {r['bulk_1mm_s_at']:.2f} / "
                   f"{r['bulk_10mm_s_at']:.2f} | {r['growth_per_s']:.1f} | "
                   f"{r['wall_columns_over_rest']:.1f} | {r['failed'] or ''} |")
    return "\n".join(out)


def _write(args, base: dict, name: str, rows: list, **extra) -> None:
    """The results file of either mode, with the run's metadata."""
    write_json(os.path.join(RESULTS, f"{name}_{args.tag}.json"), {
        "benchmark": name, "commit": commit(), "jax": jax.__version__,
        "device": str(jax.devices()[0]), "platform": platform.platform(), "dtype": "float64",
        "dx": base["dx"], "dt": base["dt"], **extra, "runs": rows})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+",
                    default=["ip1:grad_correction=1,p_art=0", "ip1:grad_correction=1",
                             "ip2:grad_correction=1"], metavar="MODEL[:KEY=VALUE,...]",
                    help="the settings compared")
    add_set(ap, DEFAULTS, "keys of every variant")
    ap.add_argument("--t-end", type=float, default=2.0, help="simulated time, s")
    ap.add_argument("--tag", default="default", help="results file tag")
    ap.add_argument("--damp", type=float, default=None, metavar="GAMMA",
                    help="damp every fluid velocity at GAMMA 1/s after each step (the tank; is the "
                         "noise an inertial instability?)")
    ap.add_argument("--flume", type=float, default=None,
                    help="flume length, m: the solitary_wave flume with the paddle held instead of the tank")
    ap.add_argument("--theory", default="rayleigh", choices=("rayleigh", "boussinesq"),
                    help="--flume: the solitary wave whose readings the noise is added to (rayleigh: "
                         "the default paddle law's; boussinesq: goring's)")
    ap.add_argument("--read", metavar="JSON", help="print the tables of a saved --flume result")
    args = ap.parse_args(argv)
    base = case_keys(args, DEFAULTS)
    if args.read:
        with open(args.read) as f:
            for r in json.load(f)["runs"]:
                print(flume_markdown(r))
        return 0
    if args.flume is not None:
        rows = []
        for spec in args.variants:
            rows.append(run_flume(spec, args.flume, base, theory=args.theory))
            print(flume_markdown(rows[-1]), flush=True)
        _write(args, base, "still_water_flume", rows)
        return 0
    if args.damp is not None:
        rows = []
        for spec in args.variants:
            rows.append(run_damped(spec, args.damp, base, args.t_end))
            r = rows[-1]
            print(f"{spec}, damped at {args.damp:g}/s: rms speed (mm/s) at "
                  + ", ".join(f"{t:.2f} s {1e3 * u:.2f}" for t, u in zip(r["t"], r["rms"])
                              if abs(t / 0.2 - round(t / 0.2)) < 1e-6)
                  + f"; growth from 0.2 s {r['growth_per_s']:.1f} /s", flush=True)
        _write(args, base, "still_water_damped", rows, gamma=args.damp, t_end=args.t_end)
        return 0
    rows = []
    for spec in args.variants:
        r = run_variant(spec, base, args.t_end)
        rows.append(r)
        print(f"{spec}: bulk {1e3 * r['u_bulk']['1.0']:.1f} mm/s at 1 s, surface rows "
              f"{1e3 * r['u_top']['1.0']:.1f} mm/s ({r['wall_s']:.0f} s)", flush=True)
    print(markdown(rows))
    _write(args, base, "still_water", rows, t_end=args.t_end)
    return 0


if __name__ == "__main__":
    sys.exit(main())
