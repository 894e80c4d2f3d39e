"""Command line: ``jaxmps cases | run | plot`` (``docs/interfaces.md``).

Exit codes: 0 success; 2 invalid input (one message on stderr, no traceback, no file written);
1 a run that failed numerically (message with step and cause; output up to the last good frame).
"""
from __future__ import annotations

import argparse
import os
import sys

USAGE_EXIT, FAIL_EXIT = 2, 1


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2 with one line
        self.exit(USAGE_EXIT, f"jaxmps: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="jaxmps", description="Differentiable MPS simulator on JAX.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    c = sub.add_parser("cases", help="list the cases (with --keys CASE: the keys of one case)")
    c.add_argument("--keys", metavar="CASE", help="list every settable key of CASE")

    r = sub.add_parser("run", help="run a case and write an HDF5 run file")
    r.add_argument("case")
    r.add_argument("--model", help="pressure model: bp (default), ip1, ip2")
    r.add_argument("--dx", type=str, help="particle spacing, m")
    r.add_argument("--dt", type=str, help="time step, s")
    r.add_argument("--t-end", type=str, help="simulated time, s")
    r.add_argument("--out", help="run file (default CASE.h5)")
    r.add_argument("--every", type=int, help="save a frame every N steps")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case or model key (repeatable); lists are comma-separated")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--float32", action="store_true", help="single precision (default float64)")
    r.add_argument("--plot", metavar="DIR", help="also write the standard figures into DIR")
    r.add_argument("--resume", metavar="FILE.h5",
                   help="continue a killed or crashed run from the last checkpoint in FILE.h5 "
                        "(its settings are used; the other options are ignored)")

    pl = sub.add_parser("plot", help="figures of a run file")
    pl.add_argument("file")
    pl.add_argument("--out", help="output folder (default: FILE without .h5, plus _plots)")
    pl.add_argument("--movie", action="store_true", help="also write an animated GIF")
    return p


def _fail(msg: str, code: int) -> int:
    sys.stderr.write(f"jaxmps: error: {msg}\n")
    return code


def _cmd_cases(args) -> int:
    from .cases import CASES, case_keys

    if args.keys:
        try:
            keys = case_keys(args.keys)
        except ValueError as e:
            return _fail(str(e), USAGE_EXIT)
        for k, key in keys.items():
            rng = "" if key.type in ("str", "bool") else f" [{key.lo:g}, {key.hi:g}]"
            print(f"{k:16s} {key.type:6s} default={key.default!s:10s}{rng} {key.units}  "
                  f"{key.description}")
        return 0
    for name, spec in CASES.items():
        print(f"{name:14s} {spec.description}")
    return 0


def _cmd_run(args) -> int:
    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)  # the application, not the library, decides
    from . import make_case, simulate
    from .driver import SimulationError
    from .validation import ConfigError, Key

    if args.resume:
        return _resume(args)

    overrides = {}
    for item in args.set:
        if "=" not in item:
            return _fail(f"--set {item!r} must be KEY=VALUE", USAGE_EXIT)
        k, v = item.split("=", 1)
        overrides[k.strip()] = v.strip()
    if args.model:
        overrides["model"] = args.model
    if args.dx is not None:
        overrides["dx"] = args.dx
    if args.dt is not None:
        overrides["dt"] = args.dt
    try:
        t_end = None
        if args.t_end is not None:
            t_end = Key(1.0, lo=0.0, hi=1e6, open_lo=True, units="s").parse("t_end", args.t_end)
        if args.every is not None and args.every < 1:
            raise ConfigError(f"--every={args.every} must be a positive number of steps")
        case = make_case(args.case, **overrides)
    except ConfigError as e:
        return _fail(str(e), USAGE_EXIT)
    out = args.out or f"{args.case}.h5"
    if os.path.dirname(out) and not os.path.isdir(os.path.dirname(out)):
        return _fail(f"--out {out!r}: folder {os.path.dirname(out)!r} does not exist", USAGE_EXIT)
    counts = case.kind_counts()
    sys.stderr.write(f"jaxmps: {case.name} model={case.cfg.model} dx={case.cfg.l0:g} m "
                     f"dt={case.dt:g} s particles={sum(counts.values())} {counts}\n")
    code = 0
    try:
        run = simulate(case, t_end, out=out, every=args.every, progress=not args.quiet,
                       keep_frames=bool(args.plot))
    except SimulationError as e:
        sys.stderr.write(f"jaxmps: error: {e}\n")
        run, code = e.run, FAIL_EXIT
    _summarise(run, out)
    if args.plot and code == 0:
        from .plots import plot_run

        for p in plot_run(run, args.plot):
            print(f"figure {p}")
    return code


def _summarise(run, out) -> None:
    s = run.summary
    counts = s["particles"]
    print(f"case {run.case}  model {run.model}  particles {sum(counts.values())}  "
          f"steps {s['steps']}  simulated {s['simulated_time']:.3f} s  wall {s['wall_time_s']:.1f} s "
          f"(first chunk incl. compile {s['first_chunk_s']:.1f} s, {s['ms_per_step']:.1f} ms/step)")
    print(f"CG iterations mean {s['cg_iterations_mean']:.1f} max {s['cg_iterations_max']}  "
          f"Courant max {s['courant_max']:.3f}  neighbour capacity {s['max_neighbors']}  "
          f"removed particles {s['removed_particles']}")
    for name, (lo, hi) in s["probe_extremes"].items():
        print(f"  {name:20s} min {lo:12.5g}  max {hi:12.5g}")
    print(f"run file {out} (+ {os.path.splitext(out)[0]}.xdmf for ParaView)")


def _resume(args) -> int:
    import json

    from .driver import SimulationError, resume
    from .io import RunFileError, read_checkpoint

    try:
        ck = read_checkpoint(args.resume)
        case = json.loads(ck["attrs"]["resume"]).get("case")
        if case != args.case:
            return _fail(f"--resume {args.resume!r} holds a {case!r} run, not {args.case!r}",
                         USAGE_EXIT)
        sys.stderr.write(f"jaxmps: resuming {args.resume} from step {ck['step']}\n")
        run = resume(args.resume, progress=not args.quiet)
    except RunFileError as e:
        return _fail(str(e), USAGE_EXIT)
    except SimulationError as e:
        sys.stderr.write(f"jaxmps: error: {e}\n")
        _summarise(e.run, args.resume)
        return FAIL_EXIT
    _summarise(run, args.resume)
    return 0


def _cmd_plot(args) -> int:
    from .io import RunFileError, load

    try:
        run = load(args.file)
    except RunFileError as e:
        return _fail(str(e), USAGE_EXIT)
    from .plots import plot_run

    out = args.out or os.path.splitext(args.file)[0] + "_plots"
    for p in plot_run(run, out, movie_too=args.movie):
        print(p)
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return {"cases": _cmd_cases, "run": _cmd_run, "plot": _cmd_plot}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
