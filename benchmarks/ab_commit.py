"""Same-process A/B of two versions of jaxmps: a git commit against the working tree, timed alternately.

    python benchmarks/ab_commit.py --base 8c0506c
    python benchmarks/ab_commit.py --base HEAD~3 --models ip1 --dx 0.005 --t0 0.05 --reps 6

This machine's speed drifts by 10-50 % from minute to minute, so a "before" measured in one
process and an "after" in another compare the machine, not the code. Here the package at
``--base`` is extracted with ``git archive`` into a temporary folder as ``jaxmps_base`` (the
package imports itself relatively, so it loads beside the working tree's ``jaxmps``), each model's
dam break is built and run to ``--t0`` with each version's own defaults, and the two versions'
``--length``-step scans alternate ``--reps`` times. The minimum is the figure to compare (the
median beside it). Prints a table and writes ``benchmarks/results/ab_commit_<base>.json``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import platform
import subprocess
import sys
import tempfile

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from _util import alternate, commit, run_to, write_json  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def load_base(rev: str, folder: str):
    """The package as of git revision ``rev``, imported as ``jaxmps_base``."""
    tar = subprocess.run(["git", "-C", ROOT, "archive", rev, "jaxmps"], check=True,
                         capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", folder], input=tar, check=True)
    os.rename(os.path.join(folder, "jaxmps"), os.path.join(folder, "jaxmps_base"))
    sys.path.insert(0, folder)
    return importlib.import_module("jaxmps_base")


def prepare(pkg, model: str, dx: float, t0: float, length: int):
    """(scan, state at t0, params) for one version."""
    case = pkg.make_case("dam_break", dx=dx, model=model)
    s = run_to(pkg.solver.make_chunk(case.cfg, case.model, (), 50), case.state, case.params, t0, 50)
    scan = pkg.solver.make_chunk(case.cfg, case.model, (), length)
    jax.block_until_ready(scan(s, case.params, jnp.int32(length)))  # compile
    return scan, s, case.params


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision to compare against")
    ap.add_argument("--models", nargs="+", default=["ip1", "bp", "ip2"])
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--t0", type=float, default=0.25, help="s, the state both versions are timed from")
    ap.add_argument("--length", type=int, default=20, help="steps per timed scan")
    ap.add_argument("--reps", type=int, default=12)
    args = ap.parse_args(argv)

    import jaxmps

    with tempfile.TemporaryDirectory() as folder:
        base = load_base(args.base, folder)
        rows = []
        for model in args.models:
            runs = {"base": prepare(base, model, args.dx, args.t0, args.length),
                    "tree": prepare(jaxmps, model, args.dx, args.t0, args.length)}
            ms, cpu, last = alternate(
                {k: (lambda scan=scan, s=s, prm=prm: scan(s, prm, jnp.int32(args.length)))
                 for k, (scan, s, prm) in runs.items()}, args.reps, args.length)
            its = {k: float(np.mean(last[k][1]["cg_iterations"])) for k in runs}
            row = {"model": model, "particles": int(runs["tree"][1].position.shape[0])}
            for k in runs:
                row.update({f"{k}_ms_min": min(ms[k]), f"{k}_ms_median": float(np.median(ms[k])),
                            f"{k}_cpu_ms_min": min(cpu[k]), f"{k}_cg_iterations": its[k]})
            row["ratio_min"] = row["tree_ms_min"] / row["base_ms_min"]
            row["ratio_median"] = row["tree_ms_median"] / row["base_ms_median"]
            row["ratio_cpu_min"] = row["tree_cpu_ms_min"] / row["base_cpu_ms_min"]
            rows.append(row)
            print(f"{model}: base {row['base_ms_min']:.2f} ms/step, tree {row['tree_ms_min']:.2f} "
                  f"(ratio {row['ratio_min']:.3f})", flush=True)

    print(f"\ndam_break dx {args.dx:g}, from t = {args.t0:g} s, {args.reps} alternating "
          f"{args.length}-step scans; base {args.base}, tree {commit()}")
    print("| model | base ms/step min (median) | tree ms/step min (median) | tree / base min (median) "
          "| CPU ms/step base / tree (ratio) | CG it base / tree |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['model']} | {r['base_ms_min']:.2f} ({r['base_ms_median']:.2f}) | "
              f"{r['tree_ms_min']:.2f} ({r['tree_ms_median']:.2f}) | {r['ratio_min']:.3f} "
              f"({r['ratio_median']:.3f}) | {r['base_cpu_ms_min']:.2f} / {r['tree_cpu_ms_min']:.2f} "
              f"({r['ratio_cpu_min']:.3f}) | {r['base_cg_iterations']:.1f} / {r['tree_cg_iterations']:.1f} |")
    tag = args.base.replace("/", "_").replace("~", "-")
    write_json(os.path.join(HERE, "results", f"ab_commit_{tag}.json"), {
        "benchmark": "ab_commit", "commit": commit(), "base": args.base, "jax": jax.__version__,
        "device": str(jax.devices()[0]), "platform": platform.platform(), "dtype": "float64",
        "case": "dam_break", "dx": args.dx, "t0": args.t0, "length": args.length,
        "reps": args.reps, "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
