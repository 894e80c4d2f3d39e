"""Same-process A/B of two versions of jaxmps: a git commit against the working tree, timed alternately.

Measures, per model (``--sweep model=ip1,bp,ip2``), the dam break run to ``--t0`` with each version's
own defaults, then both versions' ``--length``-step scans alternating ``--reps`` times: wall ms/step
(minimum and median), CPU ms/step of all threads, CG iterations per step, and the ratios tree / base.
No external reference: the base commit is the baseline; the minimum is the figure to compare.

    python benchmarks/perf/ab_commit.py --base 8c0506c
    python benchmarks/perf/ab_commit.py --base HEAD~3 --sweep model=ip1 --set dx=0.005 --t0 0.05 --reps 6
    python benchmarks/perf/ab_commit.py --base 012f87c --t0 0 --length 2000 --reps 4   # whole runs

This machine's speed drifts by 10-50 % from minute to minute, so a "before" measured in one process
and an "after" in another compare the machine, not the code. Here the package at ``--base`` is
extracted with ``git archive`` into a temporary folder and imported under the name ``jaxmps`` with
its own ``sys.modules`` entries (:func:`load_base`); every call into it runs with those entries in
place (:func:`as_base`), so a version whose modules import each other absolutely
(``from jaxmps.core.state import ...``) loads beside the working tree's ``jaxmps`` as well as one
with relative imports. ``--set`` keys (default dx=0.01) go to both versions' ``make_case`` (a key
the base does not know fails there).

Runtime on the 2-core CPU: about 2 min for the default three models at dx 0.01 (per model two runs
to t0 = 0.25 s, two compiles, 12 x 2 x 20 steps); about 4 min a model for whole 2000-step runs.

Writes ``benchmarks/results/ab_commit_<base>.json``.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import inspect
import os
import platform
import subprocess
import sys
import tempfile

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # benchmarks/: _util
from _util import RESULTS, ROOT, add_set, add_sweep, alternate, case_keys, commit, parse_sweep, run_to, write_json  # noqa: E402

DEFAULTS = {"dx": 0.01}
SWEEP = {"model": ["ip1", "bp", "ip2"]}


def _ours(name: str) -> bool:
    return name == "jaxmps" or name.startswith("jaxmps.")


def load_base(rev: str, folder: str):
    """The package as of git revision ``rev``: (its top module, its ``sys.modules`` entries).
    The working tree's ``jaxmps`` modules are set aside while it imports and put back after."""
    tar = subprocess.run(["git", "-C", ROOT, "archive", rev, "jaxmps"], check=True,
                         capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", folder], input=tar, check=True)
    tree = {k: sys.modules.pop(k) for k in [k for k in sys.modules if _ours(k)]}
    sys.path.insert(0, folder)
    try:
        pkg = importlib.import_module("jaxmps")
    finally:
        sys.path.remove(folder)
        base = {k: sys.modules.pop(k) for k in [k for k in sys.modules if _ours(k)]}
        sys.modules.update(tree)
    return pkg, base


@contextlib.contextmanager
def as_base(modules: dict | None):
    """The base version's modules in ``sys.modules`` for the duration (none: the tree's), so that
    imports made at call time inside the base package resolve to the base package."""
    if modules is None:
        yield
        return
    tree = {k: sys.modules.pop(k) for k in [k for k in sys.modules if _ours(k)]}
    sys.modules.update(modules)
    try:
        yield
    finally:
        for k in [k for k in sys.modules if _ours(k)]:
            modules[k] = sys.modules.pop(k)  # keeps modules the base imported lazily
        sys.modules.update(tree)


def make_chunk(pkg, case, length: int):
    """``pkg.solver.make_chunk`` of either signature: (cfg, probes, length), the model in the
    config, or the older (cfg, model, probes, length)."""
    if "model" in inspect.signature(pkg.solver.make_chunk).parameters:
        return pkg.solver.make_chunk(case.cfg, case.model, (), length)
    return pkg.solver.make_chunk(case.cfg, (), length)


def prepare(pkg, modules, keys: dict, t0: float, length: int):
    """(scan, state at t0, params) for one version."""
    with as_base(modules):
        case = pkg.make_case("dam_break", **keys)
        s = run_to(make_chunk(pkg, case, 50), case.state, case.params, t0, 50)
        scan = make_chunk(pkg, case, length)
        jax.block_until_ready(scan(s, case.params, jnp.int32(length)))  # compile
    return scan, s, case.params, modules


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision to compare against")
    add_set(ap, DEFAULTS, "dam_break keys for both versions")
    add_sweep(ap, SWEEP)
    ap.add_argument("--t0", type=float, default=0.25, help="s, the state both versions are timed from")
    ap.add_argument("--length", type=int, default=20, help="steps per timed scan")
    ap.add_argument("--reps", type=int, default=12, help="alternating rounds")
    args = ap.parse_args(argv)
    keys = case_keys(args, DEFAULTS)

    import jaxmps

    def timed(scan, s, prm, modules):
        def call():
            with as_base(modules):
                return scan(s, prm, jnp.int32(args.length))
        return call

    with tempfile.TemporaryDirectory() as folder:
        base, base_modules = load_base(args.base, folder)
        rows = []
        for model in parse_sweep(args.sweep, SWEEP, allowed=SWEEP)["model"]:
            kw = {**keys, "model": model}
            runs = {"base": prepare(base, base_modules, kw, args.t0, args.length),
                    "tree": prepare(jaxmps, None, kw, args.t0, args.length)}
            ms, cpu, last = alternate({k: timed(*r) for k, r in runs.items()}, args.reps, args.length)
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

    print(f"\ndam_break dx {keys['dx']:g}, from t = {args.t0:g} s, {args.reps} alternating "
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
    write_json(os.path.join(RESULTS, f"ab_commit_{tag}.json"), {
        "benchmark": "ab_commit", "commit": commit(), "base": args.base, "jax": jax.__version__,
        "device": str(jax.devices()[0]), "platform": platform.platform(), "dtype": "float64",
        "case": "dam_break", "dx": keys["dx"], "t0": args.t0, "length": args.length,
        "reps": args.reps, "runs": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
