"""Which wave each height-aimed paddle law makes in an ideal fluid: the analytic paddle records of
``goring`` and ``rayleigh`` run through the fully nonlinear Serre equations and Peregrine's
Boussinesq equations (:func:`jaxmps.analysis.boussinesq.flume`). No particles: it says what the
paddle alone does, so that an MPS reading can be split into the paddle's share and the scheme's.

Measures, per equations, law and height H: the crest at the MPS flume's gauges (1, 1.5, ..., 4 m;
% of H, against the target H), its slope along the flume (% of H per m), the celerity fitted to the
arrivals against the law's theory (%), and the reference's volume error.

    python benchmarks/studies/paddle_reference.py                      # five heights, both laws
    python benchmarks/studies/paddle_reference.py --sweep H=0.07 equations=serre
    python benchmarks/studies/paddle_reference.py --sweep t0_scale=1.0,1.05,1.1,1.15,1.2,1.3 equations=serre \
        --tag stroke

``--sweep t0_scale=F,...`` runs the study's half-cosine ``stroke`` law instead (the laws are then
ignored), with A the rayleigh law's stroke 2H/(kh) (the volume of the wave that forms) and t0 = F
times ``cases.flume.default_stroke``'s (peak speed matched to c H/(h + H)): the crest it makes, and
by interpolation the t0 that puts the 2 m crest at H, which is how to size A and t0 for a target
height without particles. ``--set`` takes the flume's ``h`` (still-water depth, m) and
``flume_length`` (m), and ``dx``, the reference's grid spacing (m); defaults h=0.2 flume_length=6.0
dx=0.01.

Runtime on the 2-core CPU: about 2 min for the default (both laws x five heights x two equations),
about 3 min for the stroke scan (measured 2026-12-24).

Prints a table and writes ``benchmarks/results/paddle_reference_<tag>.json``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, add_set, add_sweep, case_keys, commit, parse_sweep, write_json  # noqa: E402

HEIGHTS = (0.02, 0.035, 0.05, 0.06, 0.07)
GAUGES = np.arange(1.0, 4.01, 0.5)  # the MPS flume's volume gauges, m
DEFAULTS = {"h": 0.2, "flume_length": 6.0, "dx": 0.01}
SWEEP = {"H": list(HEIGHTS), "paddle_law": ["goring", "rayleigh"], "equations": ["serre", "peregrine"],
         "t0_scale": []}


def one(law: str, H: float, h: float, length: float, dx: float, equations: str,
        t0_scale: float | None = None) -> dict:
    """Crest (fraction of H) at every gauge, its slope along the flume, and the fitted celerity.
    ``t0_scale``: the stroke law (``law`` is then ignored), A = the rayleigh stroke and t0 this
    multiple of the matched-speed default."""
    import jax
    import jax.numpy as jnp

    import jaxmps
    from jaxmps.analysis import boussinesq, waves
    from jaxmps.cases.flume import default_stroke
    from jaxmps.core.constants import G
    from jaxmps.motion.paddles import LAWS, solitary_constants

    theory = "rayleigh" if t0_scale is not None else LAWS[law].theory
    k, c, S, _ = solitary_constants(H, h, G, theory)
    t_end = waves.crest_time(GAUGES[-1], H, h, theory=theory) + 3.0 / (k * c)
    prm = jaxmps.make_params(paddle_H=H, paddle_h=h)
    if t0_scale is not None:
        law = "stroke"
        A_def, t0_def = default_stroke(H, h)
        t0 = t0_scale * t0_def * S / A_def  # at A = S, the default's peak speed when F = 1
        prm = prm.replace(paddle_A=S, paddle_t0=t0)
        t_end += t0
    t = np.arange(0.0, t_end, 1e-3)
    X = np.asarray(jax.vmap(lambda s: LAWS[law].position(s, prm))(jnp.asarray(t)))
    t0 = time.perf_counter()
    ref = boussinesq.flume(t, X - X[0], h, length, GAUGES, t_end=t_end, dx=dx,
                           equations=equations)
    crest = np.max(ref["eta"], axis=1) / H - 1.0
    cf = waves.celerity_fit(ref["t"], ref["eta"], GAUGES, H, h, theory=theory)
    return {"law": law, "H": H, "h": h, "equations": equations, "dx": dx, "length": length,
            "stroke_A": float(prm.paddle_A) if t0_scale is not None else None,
            "stroke_t0": float(prm.paddle_t0) if t0_scale is not None else None,
            "t0_scale": t0_scale,
            "gauges": GAUGES.tolist(), "crest_error": crest.tolist(),
            "crest_per_m": float(np.polyfit(GAUGES, crest, 1)[0]),
            "celerity_error": cf["celerity_error"], "volume_error_max": float(np.max(np.abs(ref["volume"]))),
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_set(ap, DEFAULTS, "h (m), flume_length (m) and the reference's grid dx (m)")
    add_sweep(ap, SWEEP)
    ap.add_argument("--tag", default="default", help="results file tag")
    a = ap.parse_args(argv)
    keys = case_keys(a, DEFAULTS)
    h, length, dx = (float(keys[k]) for k in ("h", "flume_length", "dx"))
    sw = parse_sweep(a.sweep, SWEEP, allowed=SWEEP)
    stroke = sw["t0_scale"]
    import jax
    jax.config.update("jax_enable_x64", True)

    if stroke:
        rows = [one("stroke", H, h, length, dx, eq, f)
                for eq in sw["equations"] for H in sw["H"] for f in stroke]
    else:
        rows = [one(law, H, h, length, dx, eq)
                for eq in sw["equations"] for law in sw["paddle_law"] for H in sw["H"]]
    print("| equations | law | H (m) | crest at " + ", ".join(f"{x:g}" for x in GAUGES)
          + " m (% of H) | slope (% of H per m) | celerity (%) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        cr = " ".join(f"{100 * v:+.1f}" for v in r["crest_error"])
        law = r["law"] + (f" A {r['stroke_A']:.4f} t0 {r['stroke_t0']:.3f}" if r["t0_scale"] else "")
        print(f"| {r['equations']} | {law} | {r['H']:g} | {cr} | {100 * r['crest_per_m']:+.2f} "
              f"| {100 * r['celerity_error']:+.2f} |")
    if len(stroke) > 1:  # the t0 whose 2 m crest is H, by linear interpolation
        i2 = int(np.argmin(np.abs(GAUGES - 2.0)))
        for eq in sw["equations"]:
            for H in sw["H"]:
                rr = sorted((r for r in rows if r["H"] == H and r["equations"] == eq),
                            key=lambda r: r["stroke_t0"])
                e = np.array([r["crest_error"][i2] for r in rr])
                t0s = np.array([r["stroke_t0"] for r in rr])
                hit = [t0s[j] - e[j] * (t0s[j + 1] - t0s[j]) / (e[j + 1] - e[j])
                       for j in range(len(e) - 1) if e[j] * e[j + 1] <= 0 and e[j] != e[j + 1]]
                print(f"{eq} H={H:g}: A = {rr[0]['stroke_A']:.4f} m; t0 for a 2 m crest of H: "
                      + (", ".join(f"{x:.3f} s" for x in hit) if hit else "outside the scan"))
    write_json(os.path.join(RESULTS, f"paddle_reference_{a.tag}.json"),
               {"commit": commit(), "jax": jax.__version__, "argv": sys.argv[1:], "runs": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
