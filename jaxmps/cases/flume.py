"""Wave flumes with a piston wave-maker: the ``solitary_wave`` case .

Geometry on the square lattice of spacing l0 (conventions of :mod:`jaxmps.boundaries`):

- fixed walls: the floor's first wall layer on z = 0 (or on the bed line z_b(x) of a reef), the
  end wall's on x = L, built as one solid region (:func:`~jaxmps.boundaries.solid_region`), so
  floor, slope and end wall share one gap-free layering;
- the piston paddle: wall + dummy layers with the wetted face on x = 0 and nodes from z = l0 up,
  sliding over the floor; its particle slots are one contiguous block moved by a
  :class:`~jaxmps.wavemaker.PistonMotion` inside the compiled step;
- water: every lattice node with 0 < x < L, above the bed and at most h high. h is rounded to a
  whole number of spacings (the water column of n nodes is n l0 deep), and the paddle law uses
  that depth.
- ``lattice="hex"`` (flat bed only): fluid, floor, paddle and end wall are one hexagonal lattice
  of the same number density (:func:`jaxmps.boundaries.hex_nodes`, rows 0.9306 l0 apart), cut at
  the same wall faces (x = l0/2 for the paddle, L - l0/2, z = l0/2); the depth is rounded to whole
  rows. On the square lattice, still water under gravity is linearly unstable: with the p-hat
  gradient its rows slide against each other (``docs/results/still_water.md``);
  the hex lattice has no such mode in the bulk.

Probes: ``paddle_x`` (paddle displacement, m), ``gauge_WH`` (eta at x = 2.0 m from the paddle's rest
position) and ``gauge_1 ..`` at the ``gauges`` positions (:class:`~jaxmps.probes.WaveGauge`: the
highest particle), and at the same places ``volume_WH``, ``volume_1 ..``
(:class:`~jaxmps.probes.VolumeGauge`: the water volume over the gauge, blind to particles that
rise or spread at the surface without adding water).
"""
from __future__ import annotations

import math

import numpy as np

from jaxmps.analysis import waves
from jaxmps.analysis.waves import GAUGE_WH, standing_wave_frequency
from jaxmps.cases import boundaries
from jaxmps.cases.probes import ModalAmplitude, PaddleDisplacement, VolumeGauge, WaveGauge, gauge_window
from jaxmps.cases.registry import CaseSpec, Geometry, register, wall_layers
from jaxmps.core.config import HEX_ROW, HEX_SPACING, LATTICES
from jaxmps.core.constants import G
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError, Key
from jaxmps.motion.paddles import LAWS, SOLITARY_LAWS, PistonMotion, get_law, peak_speed, solitary_constants

#: standard deviation of the volume gauges' Gaussian window, in spacings (at dx = 0.01 the crest
#: of H = 0.07 m is lowered by 0.15 %)
VOLUME_GAUGE_SIGMA = 1.5
#: Breaking limit of a solitary wave, H / h (McCowan 0.78)
BREAKING = 0.78


def default_stroke(H: float, h: float, g: float = G) -> tuple[float, float]:
    """(A m, t0 s) for the ``stroke`` / ``linear`` / ``cycloid`` laws aiming at height H (m).

    A = Goring's stroke S = 2H/(kh): the displaced volume A h equals the wave's volume 2H h/(kh)
    per unit width (mass balance, docs/method.md). t0 matches the half-cosine's peak speed
    pi A / (2 t0) to Goring's peak paddle speed c H / (h + H), the depth-averaged particle speed
    under the crest, which is what sets the crest height; t0 = pi A (h + H) / (2 c H).
    """
    _, c, S, _ = solitary_constants(H, h, g)
    return S, math.pi * S * (h + H) / (2.0 * c * H)


KEYS: dict[str, Key] = {
    "H": Key(0.05, lo=-100.0, hi=100.0, units="m", description="target solitary-wave height (goring / rayleigh laws)"),
    "h": Key(0.20, lo=-100.0, hi=100.0, units="m", description="still-water depth"),
    "flume_length": Key(6.0, lo=-1000.0, hi=1000.0, units="m",
                        description="paddle rest face (x = 0) to end wall"),
    "paddle_law": Key("rayleigh", type="str", choices=tuple(LAWS),
                      description="wave-maker law (rayleigh: Goring's law aimed at Rayleigh's "
                                  "solitary wave, which keeps H; goring: at Boussinesq's)"),
    "A": Key(None, lo=-100.0, hi=100.0, units="m",
             description="stroke of the stroke/linear/cycloid laws (default: Goring's S for H)"),
    "t0": Key(None, lo=0.0, hi=1e4, open_lo=True, units="s",
              description="stroke duration (default: peak speed matched to Goring's for H)"),
    "gauges": Key((1.0, 3.0, 4.0), type="floats", lo=-1000.0, hi=1000.0, units="m",
                  description="wave gauges gauge_<i> at these x (m from the paddle's rest face)"),
    "wall_height": Key(None, lo=0.0, hi=100.0, open_lo=True, units="m",
                       description="height of paddle and end wall (default 2 h)"),
    "bottom": Key("flat", type="str", choices=("flat", "reef"), description="flat bed or a reef"),
    "lattice": Key("square", type="str", choices=LATTICES,
                   description="initial particle lattice: square, or hex (flat bed only; rows "
                               "0.93 dx apart, so the depth is rounded to whole hex rows)"),
    "reef_toe": Key(3.0, lo=0.0, hi=1000.0, units="m", description="reef: toe of the slope"),
    "reef_slope": Key(0.2, lo=0.0, hi=100.0, open_lo=True, description="reef: slope dz/dx (0.2 = 1:5)"),
    "reef_rise": Key(0.10, lo=0.0, hi=100.0, open_lo=True, units="m", description="reef: height of the reef flat"),
}


def _check(s) -> None:
    H, h, L = s["H"], s["h"], s["flume_length"]
    if h <= 0:
        raise ConfigError(f"h={h:g} m: the still-water depth must be positive")
    if L <= 0:
        raise ConfigError(f"flume_length={L:g} m must be positive")
    if H <= 0:
        raise ConfigError(f"H={H:g} m: the wave height must be positive")
    if H >= BREAKING * h:
        raise ConfigError(f"H={H:g} m is at or above the breaking limit {BREAKING} h = "
                          f"{BREAKING * h:g} m: the wave would break before it forms; use a smaller H")
    if L <= GAUGE_WH:
        raise ConfigError(f"flume_length={L:g} m must exceed {GAUGE_WH} m (the gauge gauge_WH)")
    for x in s["gauges"]:
        if not 0.0 < x < L:
            raise ConfigError(f"gauge x={x:g} m is not inside the flume (0, {L:g}) m; "
                              f"set gauges=... within it")
    for k in ("paddle_H", "paddle_h", "paddle_A", "paddle_t0"):
        if s.get(k) is not None:
            raise ConfigError(f"{k} is set by the solitary_wave case from its keys; set "
                              f"{ {'paddle_H': 'H', 'paddle_h': 'h', 'paddle_A': 'A', 'paddle_t0': 't0'}[k]} instead")


def paddle_stroke(s, H, h) -> float:
    """Largest paddle displacement of the chosen law, m (checked against the flume)."""
    if s["paddle_law"] in SOLITARY_LAWS:
        return solitary_constants(H, h, G, get_law(s["paddle_law"]).theory)[2]
    return s["A"]


def build_solitary_wave(s, exclude=None) -> Geometry:
    """The flume's geometry; ``exclude(x, z) -> bool`` (vectorised, m) removes fluid and fixed-wall
    nodes where a structure will stand (:mod:`jaxmps.fsi` appends its particles after these)."""
    _check(s)
    l0, L = s["dx"], s["flume_length"]
    nw, nd = wall_layers(s)
    layers = nw + nd
    if s["lattice"] == "hex":
        n_rows = _hex_rows(s["h"], l0)
        h = n_rows * HEX_ROW * l0  # depth actually built (whole hex rows)
    else:
        n_h = boundaries.nodes(s["h"], l0)
        if n_h < 2:
            raise ConfigError(f"dx={l0:g} m is too coarse for the depth h={s['h']:g} m (needs >= 2 layers)")
        h = n_h * l0  # depth actually built (whole spacings)
    H = s["H"]
    wall_h = s["wall_height"] or 2.0 * h
    if wall_h < h + 2 * l0:
        raise ConfigError(f"wall_height={wall_h:g} m must exceed the depth h={h:g} m by 2 dx")
    law = s["paddle_law"]
    A_def, t0_def = default_stroke(H, h)
    A = s["A"] if s["A"] is not None else A_def
    t0 = s["t0"] if s["t0"] is not None else t0_def
    s = {**s, "A": A, "t0": t0}
    stroke = paddle_stroke(s, H, h)
    if stroke <= 0:
        raise ConfigError(f"stroke A={stroke:g} m drives the paddle backwards off the flume; "
                          f"A must be positive")
    # the paddle must stay well clear of the end wall, and the water it displaces must stay in
    # the flume: the level after the stroke, h L / (L - A), below the walls
    if stroke > 0.5 * L or h * L / (L - stroke) > wall_h - l0:
        raise ConfigError(
            f"the paddle stroke {stroke:.4g} m drives the paddle through the water of a "
            f"{L:g} m flume (it may travel at most half the flume, and the displaced water must "
            f"stay below the {wall_h:g} m walls); use a smaller A (or H), or a longer flume")

    if s["lattice"] == "hex":
        if s["bottom"] != "flat" or exclude is not None:
            raise ConfigError("lattice='hex' builds flat flumes only: use lattice='square' for a "
                              "reef or a structure")
        return _hex_solitary_wave(s, l0, L, n_rows, wall_h, nw, nd, H, A, t0, law)

    # fixed walls: floor / reef and end wall as one solid region
    if s["bottom"] == "reef":
        if not s["reef_rise"] < h - l0:
            raise ConfigError(f"reef_rise={s['reef_rise']:g} m leaves no water on the reef "
                              f"(depth h={h:g} m)")
        bed = boundaries.reef_bed(s["reef_toe"], s["reef_slope"], s["reef_rise"])
    else:
        def bed(x):
            return np.zeros_like(np.asarray(x, float))
    tol = 1e-9 * l0

    def solid(x, z):
        return (z <= bed(x) + tol) | ((x >= L - tol) & (z <= wall_h + tol))

    x_lo = -(2 * layers) * l0
    walls, wkinds = boundaries.solid_region((x_lo, L + (layers - 1) * l0),
                                            (-(layers - 1) * l0, wall_h), l0, solid, nw, nd)
    paddle, pkinds = boundaries.piston(wall_h, l0, nw, nd)
    nx = boundaries.nodes(L, l0)
    i, j = np.meshgrid(np.arange(1, nx), np.arange(1, n_h + 1), indexing="ij")
    fx, fz = i.ravel() * l0, j.ravel() * l0
    fluid = np.stack([fx, fz], 1)[~solid(fx, fz)]
    if exclude is not None:
        fluid = fluid[~exclude(fluid[:, 0], fluid[:, 1])]
        keep = ~exclude(walls[:, 0], walls[:, 1])
        walls, wkinds = walls[keep], wkinds[keep]
    # slot order: fluid, paddle (one contiguous moving block), fixed walls
    return _flume_geometry(s, fluid, paddle, pkinds, walls, wkinds, h, h, l0, L, wall_h, x_lo,
                           layers, H, A, t0, law)


def _flume_geometry(s, fluid, paddle, pkinds, walls, wkinds, still_level, h, l0, L, wall_h,
                    x_lo, layers, H, A, t0, law) -> Geometry:
    """Slots, probes, domain and info of a flume (either lattice) from its particles."""
    pos = np.concatenate([fluid, paddle, walls])
    kind = np.concatenate([np.full(len(fluid), Kind.FLUID, np.int8), pkinds, wkinds])
    start, stop = len(fluid), len(fluid) + len(paddle)
    motion = PistonMotion(get_law(law), start, stop)

    probes = [PaddleDisplacement("paddle_x", start, float(paddle[0, 0]), description=(
        f"paddle displacement from its rest position (wall particle #{start}), {law} law"))]
    rule = (f"eta = highest fluid particle with >= {WaveGauge.min_neighbors} fluid neighbours "
            f"within |x - x_g| <= dx, minus the still level z = {still_level:.4f} m")
    b = VOLUME_GAUGE_SIGMA * l0
    vrule = (f"eta = l0^2 sum K(x_i - x_g) over fluid particles (Gaussian window, sigma {b:g} m), "
             f"minus the same sum at rest: the water volume over the gauge")
    for name, vname, xg in [("gauge_WH", "volume_WH", GAUGE_WH)] + [
            (f"gauge_{n}", f"volume_{n}", float(x)) for n, x in enumerate(s["gauges"], 1)]:
        probes.append(WaveGauge(name, xg, still_level, l0, description=f"x = {xg:g} m: {rule}"))
        ref = l0 * l0 * float(np.sum(gauge_window(fluid[:, 0], xg, b)))
        probes.append(VolumeGauge(vname, xg, b, l0 * l0, ref, description=f"x = {xg:g} m: {vrule}"))

    pad = (layers + 1) * l0
    lo = (x_lo - pad, -(layers - 1) * l0 - pad)
    hi = (L + layers * l0 + pad, wall_h + s["domain_margin"])
    _, c, S, T = solitary_constants(H, h, G)
    theory = motion.law.theory  # whose wave a height-aimed law makes
    k_law, _, S_law, _ = solitary_constants(H, h, G, theory)
    u_max = max(peak_speed(law, H, h, A, t0), c * H / (h + H))
    params = {"paddle_H": H, "paddle_h": h, "paddle_A": A, "paddle_t0": t0}
    info = {"depth_built": h, "wave_k": k_law, "wave_theory": theory, "celerity": c,
            "paddle_stroke": S_law if law in SOLITARY_LAWS else A, "goring_stroke": S,
            "goring_duration": T, "paddle_slots": [start, stop], "stroke_A": A, "stroke_t0": t0,
            "lattice": s["lattice"]}
    # speed scale: twice the fastest of paddle and crest particle speed (splash margin)
    return Geometry(pos, kind, tuple(probes), lo, hi, 2.0 * u_max, info,
                    motions=(motion,), params=params, lattice=s["lattice"])


#: a hex node nearer a wall face than this fraction of the hex spacing is wall, not fluid, so
#: no gap opens between the water and the wall where a row ends
HEX_FACE_MARGIN = 0.25


def _hex_rows(h: float, l0: float) -> int:
    """Hex rows of a water column of depth h (m): the nearest whole number, at least 2."""
    n = int(round(h / (HEX_ROW * l0)))
    if n < 2:
        raise ConfigError(f"dx={l0:g} m is too coarse for the depth h={h:g} m (needs >= 2 rows)")
    return n


def _hex_row_z(z_face: float, row: int, l0: float) -> float:
    """z (m) of hex row ``row`` of :func:`_hex_grid` over the floor face z_face: row 0 lies half a
    row above the face."""
    dz = HEX_ROW * l0
    return z_face + 0.5 * dz + row * dz


def _hex_grid(x_face: float, z_face: float, x_range: tuple[float, float], z_top: float,
              l0: float, layers: int) -> tuple[np.ndarray, np.ndarray]:
    """Hex nodes (:func:`jaxmps.boundaries.hex_nodes`) whose row 0 lies half a row above the floor
    face z_face and whose even rows start half a spacing right of the face x_face, from ``layers``
    l0 below the floor face up to z_top (m). Returns (positions (n, 2) m, row index (n,))."""
    return boundaries.hex_nodes(x_range, (z_face - layers * l0, z_top), l0,
                                x_face + 0.5 * HEX_SPACING * l0, _hex_row_z(z_face, 0, l0))


def _hex_solitary_wave(s, l0, L, n_rows, wall_h, nw, nd, H, A, t0, law) -> Geometry:
    """The flat flume on the hexagonal lattice (see the module docstring), ``n_rows`` of water:
    the depth built is n_rows HEX_ROW l0, from the floor face z = l0/2 to the top row's upper
    half-spacing."""
    layers = nw + nd
    xp, xe, zf = 0.5 * l0, L - 0.5 * l0, 0.5 * l0  # paddle, end-wall and floor faces
    x_lo = -(2 * layers) * l0
    pos, row = _hex_grid(xp, zf, (x_lo, L + layers * l0), wall_h, l0, layers)
    x, z = pos[:, 0], pos[:, 1]
    margin = HEX_FACE_MARGIN * (HEX_SPACING * l0)
    wet = row >= 0
    fluid_m = wet & (row < n_rows) & (x > xp + margin) & (x < xe - margin)
    paddle_m = wet & (x <= xp + margin)
    fixed_m = ~wet | (x >= xe - margin)
    pk = boundaries.hex_kinds(np.maximum(xp - x, 0.0), l0, nw, nd)
    fk = boundaries.hex_kinds(np.maximum(np.maximum(zf - z, x - xe), 0.0), l0, nw, nd)
    paddle_m &= pk >= 0
    fixed_m &= (fk >= 0) & ~paddle_m
    walls, wkinds = boundaries.walls_first(pos[fixed_m], fk[fixed_m])
    # the paddle block front first (its first slot, a wetted-face node, is the probe's particle)
    paddle = pos[paddle_m]
    order = np.lexsort((paddle[:, 1], -paddle[:, 0]))
    still_level = _hex_row_z(zf, n_rows - 1, l0)  # the top row's z
    return _flume_geometry(s, pos[fluid_m], paddle[order], pk[paddle_m][order], walls, wkinds,
                           still_level, n_rows * HEX_ROW * l0, l0, L, wall_h, x_lo, layers, H, A, t0,
                           law)


STANDING_KEYS: dict[str, Key] = {
    "tank_width": Key(0.41, lo=0.0, hi=100.0, open_lo=True, units="m",
                      description="wall to wall (first wall layers); the water spans tank_width - dx"),
    "h": Key(0.20, lo=0.0, hi=100.0, open_lo=True, units="m", description="still-water depth"),
    "a": Key(0.01, lo=0.0, hi=100.0, units="m",
             description="initial amplitude of the mode-1 surface h + a cos(pi x / L) (0: still water)"),
    "wall_height": Key(None, lo=0.0, hi=100.0, open_lo=True, units="m",
                       description="side-wall height (default 2 h)"),
    "lattice": Key("square", type="str", choices=LATTICES,
                   description="initial particle lattice: square, or hex (rows 0.93 dx apart, "
                               "so the depth is rounded to whole hex rows)"),
}


def build_standing_wave(s) -> Geometry:
    """Mode-1 sloshing in a closed tank, released from rest with the surface h + a cos(k x').

    The water fills lattice nodes x = l0 .. W - l0, so it spans L = W - l0 between the walls'
    half-spacing faces (x' = x - l0 / 2) and k = pi / L; each column holds the nodes up to
    h + a cos(k x'), a staircase whose mode-1 content the probe ``mode`` reads at t = 0.
    Released from rest, the linear solution is a(t) = a cos(omega t) with omega^2 = g k tanh(k h)
    (:func:`standing_wave_frequency`); viscous decay at nu = 1e-6 m^2/s is far below 1 % per
    period, so a faster decay of ``mode`` is the scheme's numerical damping of gravity waves.
    """
    l0, W = s["dx"], s["tank_width"]
    nw, nd = wall_layers(s)
    n_h = boundaries.nodes(s["h"], l0)
    if n_h < 2:
        raise ConfigError(f"dx={l0:g} m is too coarse for the depth h={s['h']:g} m (needs >= 2 layers)")
    nx = boundaries.nodes(W, l0)
    if nx < 4:
        raise ConfigError(f"tank_width={W:g} m holds fewer than 4 spacings at dx={l0:g} m")
    h, L, a = n_h * l0, (nx - 1) * l0, s["a"]
    if a >= 0.5 * h:
        raise ConfigError(f"a={a:g} m: the amplitude must stay below half the depth h={h:g} m "
                          f"(a linear standing wave); use a smaller a")
    wall_h = s["wall_height"] or 2.0 * h
    if wall_h < h + a + 2 * l0:
        raise ConfigError(f"wall_height={wall_h:g} m must exceed h + a by 2 dx")
    k, x0 = math.pi / L, 0.5 * l0
    if s["lattice"] == "hex":
        pos, kind, fx, fz, h, top = _hex_tank(nx * l0, wall_h, h + a, l0, nw, nd, s["h"])
        row_dz = HEX_ROW * l0
    else:
        wall, kinds = boundaries.open_tank(nx * l0, wall_h, l0, nw, nd)
        i, j = np.meshgrid(np.arange(1, nx), np.arange(1, boundaries.nodes(h + a, l0) + 2), indexing="ij")
        fx, fz = i.ravel() * l0, j.ravel() * l0
        pos = np.concatenate([np.stack([fx, fz], 1), wall])
        kind = np.concatenate([np.full(len(fx), Kind.FLUID, np.int8), kinds])
        top, row_dz = h, l0  # z of the top node row at rest, the rows' spacing
    # each column to the node nearest h + eta(x): the staircase's mode-1 content is ~a
    keep = np.ones(len(pos), bool)
    keep[:len(fx)] = fz <= top + a * np.cos(k * (fx - x0)) + 0.5 * row_dz
    pos, kind = pos[keep], kind[keep]
    fluid = pos[kind == Kind.FLUID]

    def mode_sum(x):  # the probe's sum, (2/L) l0^2 sum cos(k (x - x0)), on the host
        return (2.0 / L) * l0 * l0 * float(np.sum(np.cos(k * (x - x0))))

    # reference: the still lattice (every node up to h), so a flat surface reads ~0
    ref = mode_sum(fx[fz <= top + 1e-9 * l0])
    a0 = mode_sum(fluid[:, 0]) - ref
    if a > 0 and abs(a0 - a) > 0.5 * a:
        raise ConfigError(f"a={a:g} m is not resolved at dx={l0:g} m: the lattice staircase of the "
                          f"surface holds a mode amplitude of {a0:.3g} m; use a >= dx, or a = 0 for "
                          f"still water")
    omega = standing_wave_frequency(k, h)
    probes = (ModalAmplitude("mode", x0, k, l0 * l0, ref, description=(
        f"mode-1 amplitude (2/L) int eta cos(k (x - {x0:g})) dx from the fluid volume, k = {k:.4f} 1/m; "
        f"linear theory a(t) = a(0) cos({omega:.4f} t)")),)
    pad = (nw + nd + 1) * l0
    lo, hi = (-pad, -pad), (nx * l0 + pad, wall_h + s["domain_margin"])
    info = {"depth_built": h, "length": L, "wave_k": k, "omega": omega,
            "period": 2.0 * math.pi / omega, "a_built": a0, "lattice": s["lattice"]}
    return Geometry(pos, kind, probes, lo, hi, 2.0 * a * omega / math.tanh(k * h) + 0.1, info,
                    lattice=s["lattice"])


def _hex_tank(W: float, wall_h: float, z_fill: float, l0: float, nw: int, nd: int, h_key: float):
    """An open tank (first wall layers on x = 0, x = W, z = 0; faces half a spacing inside) on
    the hexagonal lattice, its fluid nodes filled to ``z_fill`` plus a row (the caller trims them).

    Returns:
      (positions (n, 2) m, kinds (n,): fluid nodes first, then walls, then dummies; fx, fz (m) of
      the fluid nodes; the depth built (whole rows of a still column of depth ``h_key``, m); the z
      of its top row, m).
    """
    layers = nw + nd
    dz = HEX_ROW * l0
    n_rows = _hex_rows(h_key, l0)
    xl, xr, zf = 0.5 * l0, W - 0.5 * l0, 0.5 * l0
    pos, row = _hex_grid(xl, zf, (xl - layers * l0, xr + layers * l0), wall_h, l0, layers)
    x, z = pos[:, 0], pos[:, 1]
    margin = HEX_FACE_MARGIN * (HEX_SPACING * l0)
    inside = (row >= 0) & (x > xl + margin) & (x < xr - margin)
    fluid_m = inside & (z <= z_fill + dz)
    kinds = boundaries.hex_kinds(np.maximum.reduce([xl - x, x - xr, zf - z, np.zeros_like(x)]),
                                 l0, nw, nd)
    solid_m = ~inside & (kinds >= 0)
    walls, wkinds = boundaries.walls_first(pos[solid_m], kinds[solid_m])
    fluid = pos[fluid_m]
    out = np.concatenate([fluid, walls])
    kind = np.concatenate([np.full(len(fluid), Kind.FLUID, np.int8), wkinds])
    return out, kind, fluid[:, 0], fluid[:, 1], n_rows * dz, _hex_row_z(zf, n_rows - 1, l0)


register(
    CaseSpec(
        "solitary_wave", "piston wave-maker in a flat 6 m flume (h = 0.2 m): solitary waves",
        KEYS, build_solitary_wave,
        # dt = 1e-3 s at dx = 0.01 (particle speeds stay below c H/(h+H) ~ 0.5 m/s: Courant
        # < 0.06); t_end: the crest of the default H = 0.05 m wave reaches the 4 m gauge at 3.7 s
        dt=1e-3, t_end=5.0, dx_ref=0.01,
        summary=waves.summary_line, ensemble_summary=waves.ensemble_summary),
    CaseSpec(
        "standing_wave", "mode-1 sloshing in a 0.4 m tank (h = 0.2 m): frequency and numerical damping",
        STANDING_KEYS, build_standing_wave,
        # particle speeds ~ a omega / tanh(kh) ~ 0.1 m/s at a = 0.01 m; t_end: 8 periods of 0.75 s
        dt=1e-3, t_end=6.0, dx_ref=0.01),
)
