"""Command line: ``jaxmps cases | run | plot | calibrate | validate`` (see README.md).

Exit codes: 0 success; 2 invalid input (one message on stderr, no traceback, no file written);
1 a run that failed numerically (message with step and cause; output up to the last good frame).
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

USAGE_EXIT, FAIL_EXIT = 2, 1


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: exit 2 with one line
        self.exit(USAGE_EXIT, f"jaxmps: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    """The argument parser; long by design: one table of every subcommand's options."""
    p = _Parser(prog="jaxmps", description="Differentiable MPS simulator on JAX.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    c = sub.add_parser("cases", help="list the cases (with --keys CASE: the keys of one case)")
    c.add_argument("--keys", metavar="CASE", help="list every settable key of CASE")

    r = sub.add_parser("run", help="run a case and write an HDF5 run file")
    r.add_argument("case")
    _case_options(r)
    r.add_argument("--t-end", type=str, help="simulated time, s")
    r.add_argument("--out", help="run file (default CASE.h5)")
    r.add_argument("--every", type=int, help="save a frame every N steps")
    r.add_argument("--plot", metavar="DIR", help="also write the standard figures into DIR")
    r.add_argument("--realisations", type=int, default=1, metavar="N",
                   help="run N realisations whose steps differ by --spread (they differ in the "
                        "chaotic particle noise only), one run file each (FILE_r1.h5 ..), and "
                        "report their readings together (solitary_wave: mean, sd and the mean "
                        "record's crest and celerity)")
    r.add_argument("--spread", type=float, default=0.02,
                   help="--realisations: the steps cover dt (1 +- spread/2) evenly (default 0.02)")
    r.add_argument("--resume", metavar="FILE.h5",
                   help="continue a killed or crashed run from the last checkpoint in FILE.h5 "
                        "(its settings are used; the other options are ignored)")

    k = sub.add_parser("calibrate", help="fit model coefficients to a reference pressure trace "
                                         "by gradient (optax) through the whole rollout")
    k.add_argument("case")
    _case_options(k)
    k.add_argument("--fit", required=True, help="comma-separated coefficients, e.g. a0,a1 or gamma,c")
    k.add_argument("--reference", required=True, metavar="SRC[,SRC]",
                   help="CSV with t_star,p_star (needs --H) or t,p columns; or RUN.h5:PROBE; "
                        "comma-separated, one per --probe")
    k.add_argument("--probe", help="probe(s) of the case to fit, comma-separated (default: the "
                                   "case's first probe)")
    k.add_argument("--H", type=float, help="column height of the non-dimensional reference, m "
                                           "(default: the case's column_height or depth)")
    k.add_argument("--t-end", type=float, help="rollout length, s (default: end of the reference)")
    k.add_argument("--shift", type=float, default=0.0, help="add this to the reference's times, s")
    k.add_argument("--align", type=float, metavar="P",
                   help="shift the reference so that its first crossing of P (Pa) matches the "
                        "start model's (overrides --shift)")
    k.add_argument("--window", type=float, default=0.0,
                   help="moving-average window applied to both traces, s (the study: 0.1)")
    k.add_argument("--t-min", type=float, help="fit window start, s")
    k.add_argument("--t-max", type=float, help="fit window end, s")
    k.add_argument("--nondim", action="store_true",
                   help="loss and figure on p* = p/(rho g H), t* = t sqrt(g/H)")
    k.add_argument("--start", default="", help="start values, e.g. a0=0.3,a1=0.5")
    k.add_argument("--bounds", default="", help="search intervals, e.g. a0=0:0.5,a1=0.5:1.5")
    k.add_argument("--feature", default="trace",
                   help="what of each trace is compared, comma-separated for several terms: trace "
                        "(point-wise), arrival, peak, impulse, plateau, roughness (default trace)")
    k.add_argument("--estimator", choices=("differences", "windowed", "exact"), default="differences",
                   help="gradient estimator: central differences of the mean loss over "
                        "realisations (default; robust through impacts), windowed sensitivities "
                        "averaged over realisations, or the exact gradient of each realisation "
                        "through the whole rollout (non-chaotic flows)")
    k.add_argument("--step", type=float,
                   help="--estimator differences: the difference step in logit units (default 0.1, "
                        "about 10 %% of a coefficient)")
    k.add_argument("--window-steps", type=int,
                   help="--estimator windowed: steps per window of independent sensitivities "
                        "(default 50)")
    k.add_argument("--realisations", type=int,
                   help="realisations averaged by the estimator (time step jittered over "
                        "--spread; default 4 differences and windowed, 1 exact)")
    k.add_argument("--spread", type=float, default=0.02,
                   help="the realisations' steps cover dt (1 +- spread/2) (default 0.02)")
    k.add_argument("--combine", choices=("mean_loss", "loss_of_mean"), default="mean_loss",
                   help="the realisations' mean loss (default) or the loss of their mean trace")
    k.add_argument("--perturb", type=float, default=0.0,
                   help="rms start displacement of the fluid particles, fraction of dx (default 0)")
    k.add_argument("--no-slices", action="store_true",
                   help="skip the loss slices through the fit (4 forward runs per coefficient)")
    k.add_argument("--optimizer", choices=("lbfgs", "adam"),
                   help="default: lbfgs for --estimator exact, adam for the others")
    k.add_argument("--lr", type=float, default=0.05, help="Adam learning rate (logit space)")
    k.add_argument("--iterations", type=int, default=20)
    k.add_argument("--chunk", type=int, default=16, help="steps per checkpointed chunk")
    k.add_argument("--out", default="calibration", help="report folder (JSON + figures)")

    v = sub.add_parser("validate", help="run the validations against published data and write a "
                                        "report (report.md, results.json, figures)")
    v.add_argument("--tier", choices=("ci", "full"), default="ci",
                   help="ci: small and fast, the regression check (default); full: the documented "
                        "resolutions (hours on a CPU)")
    v.add_argument("--only", help="comma-separated validation names (default: all of the tier)")
    v.add_argument("--out", default="validation", help="report folder (default validation)")
    v.add_argument("--baseline", metavar="FILE.json",
                   help="recorded values: exit 1 when a quantity moved beyond its tolerance")
    v.add_argument("--write-baseline", metavar="FILE.json", help="record this run's values")
    v.add_argument("--list", action="store_true", help="list the validations and their tiers")

    pl = sub.add_parser("plot", help="figures of a run file")
    pl.add_argument("file")
    pl.add_argument("--out", help="output folder (default: FILE without .h5, plus _plots)")
    pl.add_argument("--movie", action="store_true", help="also write an animated GIF")
    return p


def _case_options(p) -> None:
    p.add_argument("--preset", help="a published experiment as a configuration of the case "
                                    "(dam_break: lobovsky_h300, buchner_2002) or named solver "
                                    "settings for any case (corrected: the recommended gradient); "
                                    "several joined by commas; --set keys override them")
    p.add_argument("--model", help="pressure model: bp (default), ip1, ip2")
    p.add_argument("--dx", type=str, help="particle spacing, m")
    p.add_argument("--dt", type=str, help="time step, s")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a case or model key (repeatable); lists are comma-separated")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--float32", action="store_true", help="single precision (default float64)")


def _overrides(args) -> dict:
    """Case overrides from --set/--model/--dx/--dt; raises ConfigError for a malformed --set."""
    from jaxmps.core.validation import ConfigError

    overrides = {}
    for item in args.set:
        if "=" not in item:
            raise ConfigError(f"--set {item!r} must be KEY=VALUE")
        k, v = item.split("=", 1)
        overrides[k.strip()] = v.strip()
    for key in ("model", "dx", "dt"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    return overrides


def _pairs(text: str, what: str) -> dict[str, str]:
    from jaxmps.core.validation import ConfigError

    out = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        if "=" not in item:
            raise ConfigError(f"--{what} {item!r} must be NAME=VALUE")
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _fail(msg: str, code: int) -> int:
    sys.stderr.write(f"jaxmps: error: {msg}\n")
    return code


def _cmd_cases(args) -> int:
    from jaxmps.cases.registry import CASES, case_keys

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
    from jaxmps.cases.registry import EXPERIMENTS, SETTINGS

    for name, (case, desc, _) in EXPERIMENTS.items():
        print(f"  --preset {name:14s} ({case}) {desc}")
    for name, (desc, keys) in SETTINGS.items():
        sets = " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in keys.items())
        print(f"  --preset {name:14s} (any case: {sets}) {desc}")
    return 0


def _cmd_run(args) -> int:
    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)  # the application, not the library, decides
    from jaxmps.core.validation import ConfigError, Key
    from jaxmps.run.driver import SimulationError
    from jaxmps.run.ensemble import realisation_steps

    from . import make_case, simulate

    if args.resume:
        return _resume(args)

    try:
        overrides = _overrides(args)
        t_end = None
        if args.t_end is not None:
            t_end = Key(1.0, lo=0.0, hi=1e6, open_lo=True, units="s").parse("t_end", args.t_end)
        if args.every is not None and args.every < 1:
            raise ConfigError(f"--every={args.every} must be a positive number of steps")
        case = make_case(args.case, preset=args.preset, **overrides)
        try:
            steps = realisation_steps(case.dt, args.realisations, args.spread)
        except ConfigError as e:  # name the options the message is about
            raise ConfigError(f"--realisations {args.realisations} --spread {args.spread:g}: {e}") from None
    except ConfigError as e:
        return _fail(str(e), USAGE_EXIT)
    out = args.out or f"{args.case}.h5"
    if os.path.dirname(out) and not os.path.isdir(os.path.dirname(out)):
        return _fail(f"--out {out!r}: folder {os.path.dirname(out)!r} does not exist", USAGE_EXIT)
    counts = case.kind_counts()
    model = case.cfg.model
    settings = " ".join(f"{k}={case.settings[k]:g}" for k in model.defaults)
    if model.divergence_source:
        settings += f" density={case.cfg.density}"
    sys.stderr.write(f"jaxmps: {case.name} model={model.name} ({settings}) dx={case.cfg.l0:g} m "
                     f"dt={case.dt:g} s particles={sum(counts.values())} {counts}\n")
    if args.realisations > 1:
        return _realisations(case, steps, t_end, out, args)
    code = 0
    try:
        run = simulate(case, t_end, out=out, every=args.every, progress=not args.quiet,
                       keep_frames=bool(args.plot))
    except SimulationError as e:
        sys.stderr.write(f"jaxmps: error: {e}\n")
        run, code = e.run, FAIL_EXIT
    _summarise(run, out)
    if args.plot and code == 0:
        from jaxmps.plots import plot_run

        for p in plot_run(run, args.plot):
            print(f"figure {p}")
    return code


def _realisations(case, steps, t_end, out, args) -> int:
    """``--realisations N``: N runs at ``steps`` (:func:`jaxmps.flume.realisation_steps`), one
    run file each, then their readings together. One compiled step serves every run (dt is a
    traced parameter) and every run gets the base step's frame interval, so the chunks match."""
    from jaxmps.cases import CASES
    from jaxmps.core.validation import ConfigError
    from jaxmps.run.driver import SimulationError, frame_plan, simulate

    from . import make_case

    n = len(steps)
    try:  # the longest step must pass the same stability checks as the base step
        make_case(args.case, preset=args.preset, **{**_overrides(args), "dt": max(steps)})
    except ConfigError as e:
        return _fail(f"--realisations {n} --spread {args.spread:g}: the longest step "
                     f"{max(steps):.6g} s: {e}", USAGE_EXIT)
    t_end = case.t_end if t_end is None else t_end
    _, every = frame_plan(t_end, case.dt, args.every)
    stem, ext = os.path.splitext(out)
    runs = []
    for k, dt in enumerate(steps, 1):
        path = f"{stem}_r{k}{ext or '.h5'}"
        sys.stderr.write(f"jaxmps: realisation {k}/{n}, dt = {dt:.6g} s -> {path}\n")
        print(f"realisation {k}/{n}  dt {dt:.6g} s  run file {path}")
        try:
            run = simulate(case, t_end, params=case.params.replace(dt=dt), out=path, every=every,
                           progress=not args.quiet, keep_frames=bool(args.plot))
        except SimulationError as e:
            # the runs so far stay on disk; a failed realisation ends the ensemble
            sys.stderr.write(f"jaxmps: error: realisation {k}/{n} (dt = {dt:.6g} s): {e}\n")
            _summarise(e.run, path)
            return FAIL_EXIT
        _summarise(run, path)
        if args.plot:
            from jaxmps.plots import plot_run

            for p in plot_run(run, os.path.join(args.plot, f"r{k}")):
                print(f"figure {p}")
        runs.append(run)
    hook = CASES[case.name].ensemble_summary
    line = hook(runs) if hook else None
    if line:
        print(line)
    return 0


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
    from jaxmps.cases import CASES

    hook = CASES[run.case].summary if run.case in CASES else None
    line = hook(run) if hook else None
    if line:
        print(line)
    print(f"run file {out} (+ {os.path.splitext(out)[0]}.xdmf for ParaView)")


def _resume(args) -> int:
    import json

    from jaxmps.run.driver import SimulationError, resume
    from jaxmps.run.io import RunFileError, read_checkpoint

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


def _cmd_calibrate(args) -> int:
    """``jaxmps calibrate``: check every option (exit 2 with one message each), build the case and
    the losses, run the fit and write its report. Long by design: the checks run in the order the
    options are read, each with its own message."""
    import dataclasses
    import math

    import jax

    if not args.float32:
        jax.config.update("jax_enable_x64", True)
    import optax

    from jaxmps import calibration as cal
    from jaxmps.core.validation import ConfigError

    from . import make_case, rollout

    try:
        case = make_case(args.case, preset=args.preset, **_overrides(args))
        fit = tuple(dict.fromkeys(filter(None, (f.strip() for f in args.fit.split(",")))))
        if not fit:
            raise ConfigError(f"--fit {args.fit!r} names no coefficient (e.g. --fit a0,a1)")
        start = {k: float(v) for k, v in _pairs(args.start, "start").items()}
        bounds = {}
        for k, v in _pairs(args.bounds, "bounds").items():
            lo, sep, hi = v.partition(":")
            if not sep or k not in fit:
                raise ConfigError(f"--bounds {k}={v}: write NAME=LO:HI for a name in --fit")
            bounds[k] = (float(lo), float(hi))
        cal.make_bounds(fit, bounds)
        unknown = set(start) - set(fit)
        if unknown:
            raise ConfigError(f"--start names {sorted(unknown)}, which are not in --fit {args.fit}")
        probes = [p.name for p in case.probes]
        chosen = [p.strip() for p in (args.probe or probes[0]).split(",")]
        sources = [r.strip() for r in args.reference.split(",")]
        if len(sources) != len(chosen):
            raise ConfigError(f"--reference names {len(sources)} traces but --probe {len(chosen)}: "
                              f"give one reference per probe, in the same order")
        for probe in chosen:
            if probe not in probes:
                raise ConfigError(f"case {case.name!r} has no probe {probe!r}; probes: "
                                  f"{', '.join(probes)}")
        if args.H is not None and not args.H > 0:
            raise ConfigError(f"--H {args.H:g}: the column height must be positive")
        H = args.H or case.settings.get("column_height") or case.settings.get("depth")
        rho, g = float(case.params.rho), abs(float(case.params.gz))
        refs = [cal.load_reference(src, H=H, rho=rho, g=g) for src in sources]
        t_end = args.t_end or min(max(float(r.time[-1]) for r in refs) + args.shift, 10.0)
        if not t_end > 0:
            raise ConfigError(f"--t-end {t_end:g} s: need a positive rollout length")
        n_steps = max(1, int(round(t_end / case.dt)))
        if args.iterations < 1 or args.chunk < 1:
            raise ConfigError("--iterations and --chunk must be positive")
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise ConfigError(f"--out {args.out!r} is a file; give a folder for the report")
        bnd = cal.make_bounds(fit, bounds)
        for k in fit:  # start values inside the bounds, before anything compiles
            bnd[k].inverse(start.get(k, float(getattr(case.params, k))))
        scale = rho * g * H if (args.nondim and H) else None
        features = [f.strip() for f in args.feature.split(",") if f.strip()]
        known = [x.value for x in cal.Feature]
        bad = next((f for f in features if f not in known), None if features else "")
        if bad is not None:
            raise ConfigError(f"--feature {args.feature!r}: {bad!r} is not one of {', '.join(known)}")
        losses = [cal.TraceLoss(pr, ref, shift=args.shift, window=args.window, t_min=args.t_min,
                                t_max=args.t_max, scale=scale, feature=cal.Feature(f))
                  for pr, ref in zip(chosen, refs) for f in features]
        if args.estimator != "windowed" and args.window_steps is not None:
            raise ConfigError(f"--window-steps is an option of --estimator windowed, not "
                              f"{args.estimator}")
        if args.estimator != "differences" and args.step is not None:
            raise ConfigError(f"--step is an option of --estimator differences, not {args.estimator}")
        if args.estimator == "differences" and args.optimizer == "lbfgs":
            raise ConfigError("--optimizer lbfgs needs gradients by reverse mode for its line "
                              "search: use it with --estimator exact or windowed, or keep adam")
        reals = cal.Realisations(args.realisations if args.realisations is not None
                                 else 1 if args.estimator == "exact" else 4,
                                 spread=args.spread, perturb=args.perturb,
                                 combine=cal.Combine(args.combine))
        estimator = {"windowed": lambda: cal.Windowed(50 if args.window_steps is None else args.window_steps, reals),
                     "differences": lambda: cal.Differences(0.1 if args.step is None else args.step, reals),
                     "exact": lambda: cal.Exact(reals)}[args.estimator]()
        if args.align is None:  # the fit window must overlap the rollout (checked before compiling)
            times = case.dt * np.arange(1, n_steps + 1)
            for ls in losses:
                ls.grid(times)
    except (ConfigError, cal.CalibrationError, ValueError) as e:
        return _fail(str(e), USAGE_EXIT)
    sys.stderr.write(f"jaxmps: calibrate {fit} of {case.name} model={case.cfg.model} "
                     f"dx={case.cfg.l0:g} m dt={case.dt:g} s against "
                     f"{', '.join(f'{r.name} on {p}' for r, p in zip(refs, chosen))}, "
                     f"{n_steps} steps, {args.estimator} estimator"
                     + (f" (windows of {estimator.window} steps)" if estimator.window else "")
                     + (f" (step {estimator.step:g})" if args.estimator == "differences" else "")
                     + f", {reals.n} realisation{'s' if reals.n > 1 else ''}\n")
    try:
        if args.align is not None:
            tr = jax.jit(lambda p: rollout(case, p, n_steps, chunk=args.chunk))(
                case.params.replace(**start))
            # one shift, from the first sensor, for all: keeps their relative arrival times
            first = losses[0].aligned(cal.Trace(np.asarray(tr["time"]),
                                                np.asarray(tr[losses[0].probe])), args.align)
            sys.stderr.write(f"jaxmps: onset alignment shifts the references by "
                             f"{first.shift:+.4f} s\n")
            losses = [dataclasses.replace(ls, shift=first.shift) for ls in losses]
        adam = args.optimizer == "adam" or (args.optimizer is None and args.estimator != "exact")
        opt = optax.adam(args.lr) if adam else None
        res = cal.calibrate(case, losses, fit, n_steps, estimator=estimator, start=start,
                            bounds=bounds, optimizer=opt, iterations=args.iterations,
                            chunk=args.chunk, progress=not args.quiet)
        res.settings["optimizer"] = f"adam(lr={args.lr:g})" if adam else "lbfgs"
        if not args.no_slices:
            res.slices = cal.loss_slices(case, losses, res, n_steps, estimator=estimator,
                                         bounds=bnd, chunk=args.chunk)
    except (ConfigError, cal.CalibrationError) as e:
        return _fail(str(e), FAIL_EXIT if isinstance(e, cal.RolloutFailed) else USAGE_EXIT)
    ts = math.sqrt(H / g) if scale else None
    paths = cal.report(res, args.out, scale=scale, time_scale=ts)
    print(f"loss {res.loss_initial:.5g} -> {res.loss_best:.5g} in {len(res.history)} iterations "
          f"({res.wall_s:.1f} s, first incl. compile {res.compile_s:.1f} s)")
    for k in fit:
        print(f"  {k:8s} {res.initial[k]:.6g} -> {res.best[k]:.6g}")
    for p in paths:
        print(p)
    return 0


def _cmd_plot(args) -> int:
    from jaxmps.run.io import RunFileError, load

    try:
        run = load(args.file)
    except RunFileError as e:
        return _fail(str(e), USAGE_EXIT)
    from jaxmps.plots import plot_run

    out = args.out or os.path.splitext(args.file)[0] + "_plots"
    for p in plot_run(run, out, movie_too=args.movie):
        print(p)
    return 0


def _cmd_validate(args) -> int:
    import json

    from jaxmps import validation
    from jaxmps.core.validation import ConfigError
    from jaxmps.validation import report

    if args.list:
        for v in validation.VALIDATIONS.values():
            print(f"{v.name:18s} {','.join(map(str, v.tiers)):8s} {v.description}")
        return 0
    baseline = None
    try:
        if args.baseline:
            try:
                with open(args.baseline) as f:
                    baseline = json.load(f)
            except (OSError, ValueError) as e:
                raise ConfigError(f"--baseline {args.baseline}: cannot be read as JSON ({e})") from None
        tier = validation.Tier(args.tier)
        validation.selected(tier, args.only)  # names checked before anything runs
    except ConfigError as e:
        sys.stderr.write(f"jaxmps: {e}\n")
        return USAGE_EXIT
    import jax

    jax.config.update("jax_enable_x64", True)  # every validation runs in float64, as jaxmps run does
    results = validation.run_validations(tier, args.only, args.out,
                                         log=lambda m: sys.stderr.write(m + "\n"),
                                         done=lambda rs: validation.write(rs, args.out))
    md, js = validation.write(results, args.out)
    print(f"report {md}, values {js}")
    if args.write_baseline:
        new = report.baseline_of(results)
        if args.only and os.path.isfile(args.write_baseline):  # a subset: merged into the file
            with open(args.write_baseline) as f:
                old = json.load(f)
            done = {r.name for r in results}
            new = {**{k: v for k, v in old.items() if k.split("/", 1)[0] not in done}, **new}
        with open(args.write_baseline, "w") as f:
            json.dump(new, f, indent=1, sort_keys=True)
        print(f"baseline {args.write_baseline}")
    missed = [f"{r.name}/{q.name}" for r in results for q in r.quantities if q.verdict == "missed"]
    print(f"{sum(len(r.quantities) for r in results)} quantities, {len(missed)} targets missed"
          + (f": {', '.join(missed)}" if missed else ""))
    failed = [r.name for r in results if r.failed]
    for r in results:
        if r.failed:
            print(f"FAILED {r.name}: {r.notes}")
    if baseline is not None:
        bad = validation.regressions(results, baseline)
        for line in bad:
            print(f"REGRESSION {line}")
        if bad:
            return FAIL_EXIT
        print("no regression beyond the stated tolerances")
    return FAIL_EXIT if failed else 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    return {"cases": _cmd_cases, "run": _cmd_run, "plot": _cmd_plot,
            "calibrate": _cmd_calibrate, "validate": _cmd_validate}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
