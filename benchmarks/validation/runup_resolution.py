"""The runup benchmarks at the second resolution: the convergence partner of each full-tier runup
validation of ``jaxmps validate`` (same readings, same report rows, another spacing).

    python benchmarks/validation/runup_resolution.py                    # every benchmark below
    python benchmarks/validation/runup_resolution.py --only bp5_caseA_dx0.04,bp4_breaking_dx0.02

| run | full tier | this script |
|---|---|---|
| BP4 H/d 0.30 (breaking) | dx 0.01 | dx 0.02 |
| BP4 H/d 0.0185 (non-breaking) | dx 0.02 | dx 0.01 |
| BP4 runup curve, six heights | dx 0.02 | dx 0.04 |
| BP5 cases A, B, C | dx 0.02, dt 1e-3 | dx 0.04, dt 4e-3 |

Runtime on the 2-core CPU, each run sharing the cores with one to three others (2026-12-25):
BP4 dx 0.02 6 min, the non-breaking case at dx 0.01 49 min, the curve at dx 0.04 18 min, BP5 at
dx 0.04 2-5 min each; about 1.5 h in all. Writes ``report.md``, ``results.json`` and a figure per run into ``--out`` (default
``benchmarks/results/runup_resolution``); the results cited in ``docs/results/runup.md`` are
``benchmarks/results/cited/runup_resolution.json``.
"""
from __future__ import annotations

import argparse
import functools
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS  # noqa: E402


def runs():
    """``{name: measure(out)}`` of every run of the table above."""
    from jaxmps.validation import runup as v
    from jaxmps.validation.report import Tier

    full = Tier.FULL
    out = {
        "bp4_breaking_dx0.02": functools.partial(v.bp4, full, hd=0.30, dx=0.02, name="bp4_breaking_dx0.02"),
        "bp4_nonbreaking_dx0.01": functools.partial(v.bp4, full, hd=0.0185, dx=0.01, name="bp4_nonbreaking_dx0.01"),
        "bp4_runup_curve_dx0.04": functools.partial(v.curve, full, dx=0.04, name="bp4_runup_curve_dx0.04"),
    }
    for c in "ABC":  # the ci tier's resolution
        out[f"bp5_case{c}_dx0.04"] = functools.partial(v.bp5, c, full, dx=0.04, dt=4e-3, name=f"bp5_case{c}_dx0.04")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", help="comma-separated run names (default: all)")
    ap.add_argument("--out", default=os.path.join(RESULTS, "runup_resolution"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from jaxmps.validation import report

    table = runs()
    names = [n.strip() for n in args.only.split(",")] if args.only else list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        ap.error(f"unknown run {', '.join(unknown)}; valid: {', '.join(table)}")
    results = []
    for n in names:
        t0 = time.perf_counter()
        r = table[n](args.out)
        r.wall_s = time.perf_counter() - t0
        results.append(r)
        md, _ = report.write(results, args.out)  # after every run: a crash keeps what was measured
        print(f"{n}: {r.wall_s:.0f} s", flush=True)
    print(f"wrote {md}")


if __name__ == "__main__":
    main()
