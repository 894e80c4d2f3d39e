"""The cases jaxmps ships : geometry, defaults, probes, and ``make_case``.

A :class:`Case` bundles the static configuration, the traced parameters, the initial state and the
probes. ``make_case(name, **overrides)`` validates every override (geometry keys, solver keys and
every :class:`~jaxmps.params.Params` leaf) before anything is compiled.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from jaxmps.cases import boundaries
from jaxmps.core.config import Density, Lattice, OutOfDomain, Preconditioner, StaticConfig, lattice_reference
from jaxmps.core.params import PARAM_SPECS, Params, make_params
from jaxmps.core.state import Kind, ParticleState, Surface
from jaxmps.core.validation import ConfigError, Key, check, check_radii
from jaxmps.models.pressure import MODELS, PressureModel, get_model
from jaxmps.numerics import neighbors, ppe
from jaxmps.numerics import operators as ops

#: Largest particle count make_case builds (a mistyped dx should fail fast, not exhaust memory).
MAX_PARTICLES = 20_000_000


@dataclasses.dataclass
class Case:
    """A ready-to-run simulation.

    Attributes:
      name: case name.
      cfg: static configuration (shapes, radii, model name, solver limits).
      params: traced coefficients; pass modified copies to ``rollout`` / ``simulate``.
      state: initial particle state.
      probes: probes evaluated after every step.
      settings: every key's value (geometry, solver, parameters), stored in the run file.
      t_end: default simulated time, s.
    """

    name: str
    cfg: StaticConfig
    params: Params
    state: ParticleState
    probes: tuple
    settings: dict[str, Any]
    t_end: float
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def model(self) -> PressureModel:
        return self.cfg.model

    @property
    def dt(self) -> float:
        return float(self.params.dt)

    @property
    def n_particles(self) -> int:
        return int(np.sum(np.asarray(self.state.active)))

    def kind_counts(self) -> dict[str, int]:
        k = np.asarray(self.state.kind)[np.asarray(self.state.active)]
        return {kk.name.lower(): int(np.sum(k == kk)) for kk in Kind if np.any(k == kk)}


# ------------------------------------------------------------------------------------------------
# keys shared by every case
SOLVER_KEYS: dict[str, Key] = {
    "dx": Key(0.01, lo=0.0, hi=1.0, open_lo=True, units="m", description="particle spacing l0"),
    "dt": Key(None, lo=0.0, hi=0.1, open_lo=True, units="s",
              description="time step (default: the case's, limited by the Courant estimate)"),
    "model": Key("qmps", type="str", choices=tuple(MODELS), description=
                 "pressure model: qmps (quiet MPS, the default) or the study's bp, ip1, ip2"),
    "re_pnd": Key(2.1, lo=1.0, hi=6.0, open_lo=True, units="l0", description="PND radius"),
    "re_grad": Key(2.1, lo=1.0, hi=6.0, open_lo=True, units="l0", description="gradient radius"),
    "re_lap": Key(3.1, lo=1.0, hi=6.0, open_lo=True, units="l0", description="Laplacian radius"),
    "re_hat": Key(0.0, lo=0.0, hi=6.0, units="l0",
                  description="radius of the pressure gradient's neighbourhood-minimum term (p_hat "
                              "and its one-body repulsion), in (1, re_grad]; 0 = re_grad, one kernel "
                              "(Koshizuka et al. 1998). 1.55 leaves the square lattice's rows-sliding "
                              "mode nearly neutral (docs/results/still_water.md)"),
    "density": Key(None, type="str", choices=tuple(d.value for d in Density), description=
                   "density measure of a divergence-based source's PND term (ip2, qmps): pnd = the "
                   "MPS number density n^k (Tanaka & Masunaga), wendland = a Wendland C2 kernel over "
                   "the same neighbours, which a change of the lattice's shape barely reads as "
                   "compression (default: the model's; qmps wendland)"),
    "skin": Key(0.45, lo=0.0, hi=2.0, units="l0", description="neighbour-list skin (rebuild when two nearby particles "
                                                              "moved skin relative to each other)"),
    "max_neighbors": Key(0, type="int", lo=0, hi=4096, description="neighbour table width K (0 = auto)"),
    "cell_capacity": Key(0, type="int", lo=0, hi=4096, description="particles per row of three cells in the cell list "
                                                                   "(0 = auto)"),
    "cg_tol": Key(0.0, lo=0.0, hi=0.1, description="CG relative residual (0 = 1e-8 in float64, 1e-5 in float32)"),
    "preconditioner": Key("additive", type="str", choices=("jacobi", "two_level", "additive"),
                          description="CG preconditioner: additive = Jacobi + coarse correction on "
                                      "aggregates (default), two_level = Jacobi-smoothed multiplicative "
                                      "two-level, jacobi = diagonal only"),
    "coarse_cell": Key(0.0, lo=0.0, hi=1000.0, units="l0", description="aggregate size of the two-level "
                                                                       "preconditioner (0 = auto: 4 l0, larger where "
                                                                       "the coarse problem would exceed 512 unknowns, "
                                                                       "up to 1,280 above ~92,000 particles)"),
    "coarse_capacity": Key(0, type="int", lo=0, hi=8192, description="coarse unknowns (occupied aggregates) of the "
                                                                     "two-level preconditioner (0 = auto: 1.1x those "
                                                                     "of the initial layout)"),
    "coarse_solve": Key("auto", type="str", choices=("auto", "dense", "multigrid"), description="solve of the "
                                                                                                "preconditioner's "
                                                                                                "coarse problem: "
                                                                                                "dense = an explicit "
                                                                                                "inverse of the "
                                                                                                "aggregates' matrix, "
                                                                                                "multigrid = 4 l0 "
                                                                                                "aggregates and a "
                                                                                                "W-cycle over 2 x 2 "
                                                                                                "aggregated grids "
                                                                                                "down to <= 512 "
                                                                                                "cells, auto = "
                                                                                                "multigrid where 4 l0 "
                                                                                                "aggregates would "
                                                                                                "exceed 2,048 "
                                                                                                "unknowns (about "
                                                                                                "30,000 particles)"),
    "coarse_refresh": Key(0, type="int", lo=0, hi=1000, description="pressure solves between rebuilds of the "
                                                                    "preconditioner's coarse level (0 = auto: 2 "
                                                                    "aggregate sides in l0, at least 8; 1 = every "
                                                                    "step; a kept level only weakens the "
                                                                    "preconditioner, the solve keeps its tolerance)"),
    "ppe_pack": Key(None, type="bool", description="pack the PPE into its Laplacian pairs once per step (default: "
                                                   "above 10,000 particles, where the CG's many matvecs repay the "
                                                   "packing)"),
    "cg_maxiter": Key(2000, type="int", lo=1, hi=100000, description="CG iteration limit"),
    "courant_max": Key(1.0, lo=0.0, hi=5.0, open_lo=True,
                       description="Courant number max|u| dt/dx at which the run stops (also the a-priori limit)"),
    "clamp_negative": Key(None, type="bool", description="clamp negative pressure to 0 (default: the model's)"),
    "collision": Key(True, type="bool", description="collision model on/off"),
    "out_of_domain": Key("stop", type="str", choices=("stop", "remove"),
                         description="a particle leaving the domain stops the run, or becomes a ghost"),
    "domain_margin": Key(1.0, lo=0.0, hi=100.0, units="m", description="free space above the tank top"),
    "wall_layers": Key(2, type="int", lo=1, hi=10, description="wall layers (pressure unknowns)"),
}
#: the Params leaves as case keys: their schema, with no default (None = the model's or the case's)
PARAM_KEYS: dict[str, Key] = {
    name: dataclasses.replace(spec, default=None) for name, spec in PARAM_SPECS.items() if name != "dt"
}


@dataclasses.dataclass(frozen=True)
class CaseSpec:
    name: str
    description: str
    keys: dict[str, Key]
    build: Callable[[dict[str, Any]], Geometry]
    dt: float  # default time step at dx = dx_ref, s (scaled with dx below it)
    t_end: float
    dx_ref: float = 0.01
    defaults: dict = dataclasses.field(default_factory=dict)  # case-specific solver defaults
    #: the case's own line of readings in the run summary (``Run -> str | None``), if any
    summary: Callable[[Any], str | None] | None = None
    #: the same for several realisations of one run (``list[Run] -> str | None``)
    ensemble_summary: Callable[[Any], str | None] | None = None


@dataclasses.dataclass(frozen=True)
class SolidSpec:
    """What a case builder says of its elastic body, for ``make_case`` to build it.

    Attributes:
      ref: (M, 2) reference positions of the solid particles, m; fixed: (M,) bool clamped ones.
      ds: solid particle spacing, m.
      start, stop: slots [start, stop) of the body's image on the fluid lattice (kind STRUCTURE).
      attach: (stop - start, 2) positions of those image particles, m.
      velocity: (M, 2) initial velocity, m/s, or None (at rest).
      plane: "strain" or "stress"; coupling: a name of :data:`jaxmps.solid.coupling.COUPLINGS`.
      solid_only: no fluid (the slots are the solid particles themselves).
      cfl: sub-step Courant number dt_s c_p / ds the sub-step count is chosen for.
      settle: seconds of damped pre-loading under the body's own weight (0 = none);
      settle_damping: its damping rate, 1/s.
    """

    ref: np.ndarray
    fixed: np.ndarray
    ds: float
    start: int
    stop: int
    attach: np.ndarray
    plane: str
    coupling: str
    solid_only: bool
    cfl: float
    velocity: np.ndarray | None = None
    settle: float = 0.0
    settle_damping: float = 0.0


@dataclasses.dataclass
class Geometry:
    """What a case builder returns: particles, probes, domain and a speed scale."""

    position: np.ndarray
    kind: np.ndarray
    probes: tuple
    domain_lo: tuple[float, ...]  # (dim,) m
    domain_hi: tuple[float, ...]
    speed_scale: float  # m/s, the fastest expected flow, for the a-priori Courant check
    info: dict[str, Any]
    motions: tuple = ()  # prescribed wall motions (jaxmps.wavemaker), static
    params: dict = dataclasses.field(default_factory=dict)  # Params leaves the geometry fixes
    solid: SolidSpec | None = None  # the elastic body, if any
    l0: float | None = None  # particle spacing when not the dx key (a solid-only case's solid_dx)
    lattice: Lattice = Lattice.SQUARE  # initial lattice: the reference values n0, lambda come from it


def wall_layers(s) -> tuple[int, int]:
    """(wall, dummy) layer counts for the largest radius of the settings ``s``."""
    r_max = max(s["re_pnd"], s["re_grad"], s["re_lap"])
    return boundaries.layer_counts(r_max, s["wall_layers"])


def domain(width, height, s, l0, layers):
    """(lo, hi) corners of the neighbour-search domain of a tank, m: ``layers`` + 1 spacings
    beyond the walls, ``domain_margin`` above the wall tops. ``width``: the horizontal extent,
    a number (2D) or one per horizontal axis (x, y in 3D)."""
    extent = (width,) if isinstance(width, (int, float)) else tuple(width)
    pad = (layers + 1) * l0
    return ((-pad,) * (len(extent) + 1),
            tuple(e + pad for e in extent) + (height + s["domain_margin"],))


def nearest(pos, mask, target) -> int:
    d = np.where(mask, np.sum((pos - np.asarray(target)) ** 2, axis=1), np.inf)
    return int(np.argmin(d))

#: every case make_case builds, by name; filled by the case modules (jaxmps.cases.tank, .flume,
#: .fsi) through :func:`register`, in the order they are imported
CASES: dict[str, CaseSpec] = {}


def register(*specs: CaseSpec) -> None:
    """Add case specs to :data:`CASES` (a name may be registered once)."""
    for spec in specs:
        if spec.name in CASES:
            raise ValueError(f"case {spec.name!r} is registered twice")
        CASES[spec.name] = spec


def case_keys(name: str) -> dict[str, Key]:
    """Every key ``make_case(name, ...)`` accepts."""
    spec = case_spec(name)
    return {**spec.keys, **SOLVER_KEYS, **PARAM_KEYS}


def case_spec(name: str) -> CaseSpec:
    """The registered spec of case ``name``; ConfigError naming the valid cases otherwise."""
    if name not in CASES:
        from jaxmps.core.validation import suggest
        raise ConfigError(f"unknown case {name!r}{suggest(name, CASES)}; valid cases: "
                          f"{', '.join(CASES)}")
    return CASES[name]


def _auto_capacity(cfg_like: dict[str, float], dim: int = 2) -> tuple[int, int]:
    """Neighbour-table width and cell-row capacity with 30 % / 25 % headroom over the lattice
    (in 3D the lattice holds 4-5x the neighbours of 2D at the same radii)."""
    cutoff = max(cfg_like["re_pnd"], cfg_like["re_grad"], cfg_like["re_lap"]) + cfg_like["skin"]
    k = lattice_reference(cutoff, dim)["N0"]
    k_cap = int(8 * math.ceil(1.3 * k / 8))
    m_cap = int(8 * math.ceil(1.25 * 3 * cutoff**dim / 8))  # a row of three cells
    return k_cap, m_cap


#: Published experiments as configurations of a case: name -> (case, description, keys).
#: 2D runs of 3D experiments: compare arrival time, first peak and plateau, not 3D details.
#: The walls are 3 H high (not the tanks' real heights) so that the run-up jet on the downstream
#: wall (up to ~2-3 H) stays in the tank instead of leaving it and lowering the later plateau.
EXPERIMENTS: dict[str, tuple[str, str, dict[str, Any]]] = {
    "lobovsky_h300": (
        "dam_break", "Lobovsky et al. (2014) H = 300 mm: tank 1.61 m, column 0.6 x 0.3 m, "
        "downstream-wall sensors 1-4 at z = 3, 15, 30, 80 mm (wall_pressure_1..4)",
        dict(tank_width=1.61, tank_height=0.9, column_width=0.6, column_height=0.3,
             sensor_heights=(0.003, 0.015, 0.03, 0.08), sensor_size=0.0)),
    "buchner_2002": (
        "dam_break", "Buchner (2002): tank 3.22 m, column 1.2 x 0.6 m, right-wall sensors "
        "P1 at z = 0.160 m and P2 at 0.584 m (wall_pressure_1, _2)",
        dict(tank_width=3.22, tank_height=1.8, column_width=1.2, column_height=0.6,
             sensor_heights=(0.16, 0.584), sensor_size=0.0)),
}

#: Named solver settings for any case: name -> (description, keys). The default model (qmps; the
#: runup beaches default to ``corrected``) brings its own settings (:class:`jaxmps.models.QMPS`);
#: ``study`` gives the study's model and settings back on every case (BP unless a model is named:
#: Koshizuka's gradient, no correction, shifting, filter or surface check, P_a = 100 Pa, r_e =
#: 2.1 l0), and ``corrected`` the IP1 setting the solitary-wave and runup validations use.
SETTINGS: dict[str, tuple[str, dict[str, Any]]] = {
    "study": (
        "the study's settings: model bp (pick ip1 or ip2 with --model), r_e = 2.1 / 2.1 / 3.1 l0, "
        "Koshizuka's gradient (p_hat_weight=1), no gradient or divergence correction, shifting, "
        "velocity filter or surface check, the PND as density, P_a = 100 Pa",
        dict(model="bp", re_pnd=2.1, re_grad=2.1, re_lap=3.1, re_hat=0.0, grad_correction=0.0,
             div_correction=0.0, density="pnd", p_hat_weight=1.0, shift=0.0, velocity_filter=0.0,
             surface_spread=0.0, surface_scan=0.0, p_art=100.0)),
    "corrected": (
        "IP1 with the corrected gradient (grad_correction=1), P_a = 10 Pa (p_art) and a 2.5 l0 "
        "gradient radius (re_grad): the setting of the solitary-wave and runup validations "
        "(docs/validation.md); the study's IP1 makes those waves 15-22 % low",
        dict(model="ip1", grad_correction=1.0, p_art=10.0, re_grad=2.5)),
}


def preset_keys(name: str, preset: str) -> dict[str, Any]:
    """The keys of ``preset``: one name of :data:`EXPERIMENTS` (for ``name``'s case) or
    :data:`SETTINGS`, or several joined by commas, applied left to right."""
    keys: dict[str, Any] = {}
    for one in (p.strip() for p in preset.split(",")):
        if one in SETTINGS:
            keys.update(SETTINGS[one][1])
        elif one in EXPERIMENTS and EXPERIMENTS[one][0] == name:
            keys.update(EXPERIMENTS[one][2])
        else:
            from jaxmps.core.validation import suggest

            mine = [k for k, v in EXPERIMENTS.items() if v[0] == name] + list(SETTINGS)
            raise ConfigError(f"unknown preset {one!r} for case {name!r}"
                              f"{suggest(one, {**EXPERIMENTS, **SETTINGS})}; presets: {', '.join(mine)}")
    return keys


def make_case(name: str, dtype=None, preset: str | None = None, **overrides) -> Case:
    """Build a case with ``overrides`` of any key in ``case_keys(name)``.
    Long by design: validation, geometry, the static configuration, the parameters and the
    initial state are built in one fixed order, each reading the results before it.

    Args:
      name: a key of ``CASES``.
      dtype: floating dtype of the state (default: float64 when jax x64 is enabled, else
        float32). float64 requires ``jax.config.update("jax_enable_x64", True)`` (the CLI does).
      preset: a key of :data:`EXPERIMENTS` for ``name``'s case or of :data:`SETTINGS`, or several
        joined by commas (``"lobovsky_h300,corrected"``); their keys, left to right, under
        ``overrides``.
      overrides: geometry, solver and parameter values, e.g. ``dx=0.02, model="bp", relax=0.2``.

    Raises:
      ConfigError: unknown name, preset or key, a value out of range, or an impossible geometry.
    """
    if preset is not None:
        overrides = {**preset_keys(name, preset), **overrides}
    spec = case_spec(name)
    s = check({**spec.defaults, **overrides}, case_keys(name), f"case {name!r}")
    dtype = jnp.dtype(dtype or jnp.result_type(float))
    if dtype == jnp.float64 and not jax.config.jax_enable_x64:
        raise ConfigError("dtype=float64 needs 64-bit JAX: set JAX_ENABLE_X64=1 or call "
                          "jax.config.update('jax_enable_x64', True) before building the case")
    model = get_model(s["model"])
    check_radii(s["re_pnd"], s["re_grad"], s["re_lap"], s["re_hat"])
    geo = spec.build(s)
    l0 = geo.l0 or s["dx"]
    if len(geo.position) > MAX_PARTICLES:
        raise ConfigError(f"dx={l0:g} m gives {len(geo.position):,} particles, more than "
                          f"{MAX_PARTICLES:,}: use a larger dx")
    # time step: the case's default, scaled with dx below dx_ref so that the Courant estimate
    # u dt / l0 stays the same; a user value is checked against the same estimate.
    dt = s["dt"] if s["dt"] is not None else spec.dt * min(1.0, l0 / spec.dx_ref)
    courant_est = geo.speed_scale * dt / l0
    # a solid-only case has no fluid: no fluid Courant or viscous limit (its sub-steps have theirs)
    fluid = not (geo.solid is not None and geo.solid.solid_only)
    if fluid and courant_est > s["courant_max"]:
        raise ConfigError(
            f"dt={dt:g} s is above the stability limit for dx={l0:g} m: the Courant estimate "
            f"u dt / dx = {courant_est:.2f} (u = {geo.speed_scale:.2f} m/s) exceeds courant_max={s['courant_max']:g}; "
            f"use dt <= {s['courant_max'] * l0 / geo.speed_scale:.3g} s")
    nu = s["nu"] if s["nu"] is not None else PARAM_SPECS["nu"].default
    if fluid and nu > 0 and dt > 0.25 * l0**2 / nu:
        raise ConfigError(f"dt={dt:g} s exceeds the viscous limit 0.25 dx^2/nu = "
                          f"{0.25 * l0**2 / nu:.3g} s")

    dim = geo.position.shape[1]
    if dim == 2 and s["gy"]:
        raise ConfigError(f"gy={s['gy']:g} m/s^2 acts along y, which a 2D case does not have: "
                          "leave it out, or run the case in 3D (dim=3) where it has one")
    values = {k: spec.default for k, spec in PARAM_SPECS.items()}
    values.update(model.defaults)
    if dim == 3:
        values.update(model.defaults_3d)
    values.update({k: s[k] for k in PARAM_KEYS if s[k] is not None})
    values.update(geo.params)
    values["dt"] = dt
    k_auto, m_auto = _auto_capacity(s, dim)
    cfg = StaticConfig(
        l0=l0, capacity=len(geo.position), domain_lo=geo.domain_lo, domain_hi=geo.domain_hi,
        model=model, re_pnd=s["re_pnd"], re_grad=s["re_grad"], re_lap=s["re_lap"],
        re_hat=s["re_hat"],
        skin=s["skin"], max_neighbors=s["max_neighbors"] or k_auto,
        cell_capacity=s["cell_capacity"] or m_auto,
        clamp_negative=model.clamp_negative if s["clamp_negative"] is None else s["clamp_negative"],
        collision=s["collision"], shifting=bool(values["shift"] > 0.0),
        velocity_filter=bool(values["velocity_filter"] > 0.0),
        grad_correction=bool(values["grad_correction"] > 0.0),
        div_correction=bool(values["div_correction"] > 0.0),
        density=Density(s["density"] or model.density),
        cg_tol=s["cg_tol"] or (1e-8 if dtype == jnp.float64 else 1e-5),
        cg_maxiter=s["cg_maxiter"], courant_max=s["courant_max"],
        preconditioner=Preconditioner(s["preconditioner"]), **coarse_level_settings(geo, l0, s),
        ppe_pack=(len(geo.position) > PACK_ABOVE) if s["ppe_pack"] is None else s["ppe_pack"],
        out_of_domain=OutOfDomain(s["out_of_domain"]), motions=geo.motions,
        table_rows=table_rows(geo.kind), lattice=Lattice(geo.lattice), dim=dim)

    if not model.divergence_source and (values["div_correction"] > 0 or s["density"] == "wendland"):
        what = (f"div_correction={values['div_correction']:g}" if values["div_correction"] > 0
                else "density=wendland")
        raise ConfigError(f"{what} acts on a divergence-based source, and model {model.name!r} "
                          "has none (its source is the PND's): use model=ip2 or qmps, or leave "
                          "it out")
    if values["surface_scan"] > 0 and values["surface_spread"] <= 0:
        raise ConfigError(f"surface_scan={values['surface_scan']:g} scans the flags that the "
                          "centroid check keeps, and that check is off (surface_spread=0): set "
                          "surface_spread > 0 as well (e.g. surface_spread=0.2)")
    if values["surface_scan"] > s["re_pnd"]:
        raise ConfigError(f"surface_scan={values['surface_scan']:g} l0 is beyond the PND radius "
                          f"re_pnd={s['re_pnd']:g} l0, the neighbourhood it scans: use "
                          f"surface_scan <= {s['re_pnd']:g}")
    params = make_params(dtype=dtype, **values)
    if geo.solid is not None:
        cfg = cfg.replace(solid=_solid_model(geo.solid, values))

    cfg, state = initial_state(geo.position, geo.kind, cfg, dtype)
    if geo.solid is not None:
        state, solid_info = _with_solid(state, geo.solid, dtype, cfg, params)
        geo.info.update(solid_info)
    settings = {**{k: v for k, v in s.items() if k not in PARAM_KEYS}, **values,
                "clamp_negative": cfg.clamp_negative, "cg_tol": cfg.cg_tol,
                "max_neighbors": cfg.max_neighbors, "cell_capacity": cfg.cell_capacity,
                "ppe_pack": cfg.ppe_pack, "density": cfg.density.value,
                **geo.info}
    return Case(name=name, cfg=cfg, params=params, state=state, probes=geo.probes,
                settings=settings, t_end=spec.t_end, overrides=dict(overrides))


def table_rows(kind) -> int | None:
    """The number R of leading slots that need a neighbour-table row for the slot kinds ``kind``
    (N,): up to the last slot that is not a dummy (``StaticConfig.table_rows``; None when that is
    every slot). The case builders store the fixed dummies last (:mod:`jaxmps.boundaries`), so
    that they only complete their neighbours' number density and cost no row: 14 % of the dam
    break's slots, 9 % of the flume's."""
    kind = np.asarray(kind)
    rows = np.flatnonzero(kind != Kind.DUMMY)
    r = int(rows[-1]) + 1 if len(rows) else len(kind)
    return None if r == len(kind) else r


#: particle count above which the PPE is packed by default (``StaticConfig.ppe_pack``). Measured on
#: the dam break (IP1, 2-core CPU, same-process A/B): packing costs 10 % at 4,428 particles (31 CG
#: iterations), breaks even at 15,228 (44) and saves 17 % at 56,028 (74).
PACK_ABOVE = 10_000


def _coarse_capacity(geo: Geometry, cell: float) -> int:
    """1.1x the aggregates (cells of side ``cell``, m) that the initial fluid and wall particles
    occupy, in multiples of 16: room for the flow to spread over more cells. Rows beyond it get
    no coarse correction (the preconditioner only weakens, CG takes more iterations).

    The coarse solve's cost grows as the square of this capacity (a dense product with the
    inverse per CG iteration), its refresh as the cube, and unused slots cost as much as used
    ones. The study's dam break occupies 277 cells at t = 0 and at most 267 inner ones during
    the run: 416 slots (1.5x) cost 27.3 ms/step (IP1, one core) against 24.0 ms at this rule's
    304, with the same iterations. Raise it with ``coarse_capacity`` for flows that spread far."""
    keep = np.isin(geo.kind, (Kind.FLUID, Kind.WALL, Kind.STRUCTURE))
    c = np.floor((geo.position[keep] - np.asarray(geo.domain_lo)) / cell).astype(np.int64)
    n_occ = len(np.unique(c, axis=0))
    return int(16 * math.ceil(1.1 * n_occ / 16))


#: most cells of a multigrid coarse solve's coarsest grid, which is inverted densely
COARSEST_CELLS = 512

#: 4 l0 aggregates above which ``coarse_solve="auto"`` takes the multigrid. Below, the dense level
#: with grown aggregates is as fast or faster: one multigrid application costs several small
#: kernels (0.34 against 0.11 ms on the 6 m flume at dx 0.01, 14,748 particles, 1,184 aggregates,
#: where a matvec costs 0.45 ms), which its fewer CG iterations (31 against 38) do not repay:
#: 1.08-1.11x the dense step; the dam break at dx 0.005 (1,056) reads 0.85 on minima, 1.04 on
#: medians. At 3,856 (dx 0.0025) it is 0.81 of the dense step, at 14,752 (dx 0.00125) 0.68.
MULTIGRID_ABOVE = 2048


def coarse_level_settings(geo: Geometry, l0: float, s: dict) -> dict:
    """Aggregate size (l0), coarse capacity, coarser grids and refresh interval of the two-level
    preconditioners.

    Auto size: 4 l0 (performance.md: 17-18 iterations whatever dx). Where that coarse problem
    exceeds :data:`MULTIGRID_ABOVE` unknowns it is solved by multigrid (``coarse_solve="auto"``):
    grids of 8, 16, ... l0 cells, sized from the layout like the first, down to one of at most
    :data:`COARSEST_CELLS`. Otherwise (or with ``coarse_solve="dense"``) the aggregates grow, by 1.25x
    until the problem holds at most :func:`coarse_unknowns_max` unknowns: its explicit inverse
    costs ~n^3 flops at every refresh and ~n^2 per CG iteration. Auto refresh: every 2 aggregate
    sides in l0 (8 steps at 4 l0): a particle moves ~0.1-0.2 l0 a step, so a level is rebuilt
    after its particles moved a fraction of an aggregate."""
    if 0.0 < s["coarse_cell"] < 1.0:
        # an aggregate smaller than a spacing holds at most one particle (and a tiny one
        # overflows the cell index): no coarse correction, only cost
        raise ConfigError(f"coarse_cell={s['coarse_cell']:g} l0 is below one spacing; use 0 "
                          f"(auto, 4 l0 or more) or a size >= 1 l0")
    cell = s["coarse_cell"] or 4.0
    cap = s["coarse_capacity"] or _coarse_capacity(geo, l0 * cell)
    solve = s["coarse_solve"]
    if solve == "auto":
        # explicit capacities, and cells too narrow for a 3 x 3 pattern, stay dense
        solve = ("multigrid" if cap > MULTIGRID_ABOVE and not s["coarse_capacity"]
                 and cell >= s["re_lap"] else "dense")
    levels = []
    if solve == "multigrid":
        if cell < s["re_lap"]:
            # narrower cells couple to cells two away: P^T A P is then no 3 x 3 pattern
            raise ConfigError(f"coarse_solve='multigrid' needs coarse_cell >= re_lap "
                              f"({cell:g} < {s['re_lap']:g} l0); use coarse_cell=0 (auto, 4 l0)")
        size, last = cell, cap
        while (last > COARSEST_CELLS or not levels) and len(levels) < 16:  # at least 2 grids
            size *= 2
            last = min(last, _coarse_capacity(geo, l0 * size))
            levels.append(last)
    elif not s["coarse_cell"] and not s["coarse_capacity"]:  # both auto
        limit = coarse_unknowns_max(len(geo.position))
        while cap > limit:
            cell *= 1.25
            cap = _coarse_capacity(geo, l0 * cell)
    refresh = s["coarse_refresh"] or max(8, int(round(2 * cell)))
    return {"coarse_cell": cell, "coarse_capacity": cap, "coarse_levels": tuple(levels),
            "coarse_refresh": refresh}


def coarse_unknowns_max(n: int) -> int:
    """Most coarse unknowns the auto sizing allows for ``n`` particles: 512 up to ~92,000
    particles, then n / 180 up to 1,280. Measured on the dam break at dx 0.00125 (214,428
    particles, IP1, 8 steps after 10): 32 l0 aggregates (304 unknowns) 143 CG iterations and
    1,257 ms/step; 16 l0 (1,056 unknowns) 79-80 iterations, 1,024 ms/step between refreshes and
    ≈ 1.1 s per refresh (the scatter-add, factorisation and inverse), i.e. ≈ 1,060 ms/step at a
    refresh every 32 steps. For smaller systems the refresh would cost more than the iterations
    it saves."""
    return int(min(1280, max(512, n / 180)))


def _solid_model(sol: SolidSpec, values: dict):
    from jaxmps.solid.coupling import get_coupling
    from jaxmps.solid.elastic import Plane, SolidModel, n_substeps

    n_sub = n_substeps(values["dt"], sol.ds, values["E"], values["poisson"], values["rho_s"],
                       sol.plane, sol.cfl)
    if n_sub > 100_000:
        raise ConfigError(f"the elastic body needs {n_sub} sub-steps per step of dt = "
                          f"{values['dt']:g} s (E = {values['E']:g} Pa, solid_dx = {sol.ds:g} m): "
                          f"reduce dt or E, or use a coarser solid_dx")
    return SolidModel(ds=sol.ds, start=sol.start, stop=sol.stop, n_sub=n_sub,
                      plane=Plane(sol.plane), coupling=get_coupling(sol.coupling),
                      solid_only=sol.solid_only)


def _with_solid(state: ParticleState, sol: SolidSpec, dtype, cfg,
                params) -> tuple[ParticleState, dict[str, float]]:
    """The state with the elastic body (pre-loaded by its weight when ``sol.settle`` > 0) and
    the settings it adds (``settle_residual_speed``, m/s, when settled)."""
    from jaxmps.solid.elastic import attached, make_solid_state, settle

    try:
        sd = make_solid_state(sol.ref, sol.fixed, sol.ds, sol.attach, dtype,
                              sol.velocity)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    info = {}
    if sol.settle > 0:  # start at the static equilibrium under its own weight
        sd, info["settle_residual_speed"] = settle(sd, cfg.solid, params, sol.settle,
                                                   sol.settle_damping)
    xa, va = attached(sd, sd.position, sd.velocity)
    sl = slice(sol.start, sol.stop)
    return state.replace(solid=sd, position=state.position.at[sl].set(xa.astype(dtype)),
                         velocity=state.velocity.at[sl].set(va.astype(dtype))), info


def initial_state(position: np.ndarray, kind: np.ndarray, cfg: StaticConfig,
                  dtype) -> tuple[StaticConfig, ParticleState]:
    """State at rest with the neighbour table and PND of the initial layout.

    Capacities too small for the initial layout are grown here (a table is never truncated).

    Returns:
      (cfg, state): the configuration with the capacities actually used, and the state.

    Raises:
      ConfigError: a particle lies outside the domain.
    """
    from jaxmps.core.state import GROWABLE, describe_status

    n = len(position)
    if cfg.rows < n and np.any(np.asarray(kind)[cfg.rows:] != Kind.DUMMY):
        raise ConfigError(f"cfg.table_rows = {cfg.rows}, but not every slot from there on is a "
                          "dummy: a fluid, wall or structure particle needs a table row; use "
                          "table_rows=jaxmps.cases.table_rows(kind)")
    x = jnp.asarray(position, dtype)
    active = jnp.ones(n, bool)
    kinds = jnp.asarray(kind, jnp.int8)
    while True:
        nbr, status = build_neighbors(x, active, cfg, kinds)
        bits = int(status)
        if bits & ~int(GROWABLE):
            raise ConfigError("initial layout: " + "; ".join(c for c, _ in describe_status(bits)))
        if not bits:
            break
        cfg = grown(cfg, bits)
    pnd = _pnd_jit(x, nbr, active, cfg)
    zero = jnp.zeros((), dtype)
    coarse = (None if cfg.preconditioner == Preconditioner.JACOBI
              else ppe.stale_coarse_level(cfg.rows, cfg.coarse_capacity, cfg.coarse_levels, cfg.dim))
    return cfg, ParticleState(
        position=x, velocity=jnp.zeros(x.shape, dtype), pressure=jnp.zeros(n, dtype),
        pnd=pnd, pnd_prev=pnd, surface=jnp.full(n, Surface.INNER, jnp.int8),
        kind=kinds, active=active, time=zero, step=jnp.int32(0),
        status=jnp.int32(0), nbr=nbr, cg_iterations=jnp.int32(0), cg_residual=zero,
        courant=zero, coarse=coarse)


@functools.partial(jax.jit, static_argnames="cfg")
def build_neighbors(x, active, cfg, kind=None):
    return neighbors.build(x, active, cfg, jnp.int32(0), kind)


@functools.partial(jax.jit, static_argnames="cfg")
def _pnd_jit(x, nbr, active, cfg):
    pairs = ops.make_pairs(x, nbr, active)
    return ops.number_density(ops.weight(pairs, cfg.re_pnd * cfg.l0), len(x))  # valid: j active


def grown(cfg: StaticConfig, bits: int) -> StaticConfig:
    """``cfg`` with the capacities named by overflow ``bits`` grown by 1.5x."""
    from jaxmps.core.state import Status

    k, m = cfg.max_neighbors, cfg.cell_capacity
    if bits & Status.NEIGHBOR_OVERFLOW:
        k = int(8 * math.ceil(1.5 * k / 8))
    if bits & Status.CELL_OVERFLOW:
        m = int(8 * math.ceil(1.5 * m / 8))
    return cfg.replace(max_neighbors=k, cell_capacity=m)


def regrow(cfg: StaticConfig, state: ParticleState, bits: int) -> tuple[StaticConfig, ParticleState]:
    """Grow the capacities named by overflow ``bits`` and rebuild the table at the state's
    positions. Used by the host driver before it redoes a chunk."""
    cfg = grown(cfg, bits)
    kind = None if state.nbr.kind is None else state.kind
    nbr, _ = build_neighbors(state.position, state.active, cfg, kind)
    return cfg, state.replace(nbr=nbr)
