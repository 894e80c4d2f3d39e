"""Elastic-structure cases : ``cantilever`` and ``oscillating_plate`` (solid
alone), ``elastic_gate`` (Antoci et al. 2007 dam break on a rubber gate) and ``reef_fsi`` (the
study's elastic structure on the reef, hit by a solitary wave), plus the beam theory they are
checked against.

Solid particles sit at the centres of ``solid_dx`` cells filling the body (so its faces are the
geometric ones); with a fluid, the structure's image on the fluid lattice (kind ``STRUCTURE``,
slots just before the trailing dummies) follows the solid by bilinear interpolation (:mod:`jaxmps.elastic`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from jaxmps.cases import boundaries
from jaxmps.cases.flume import KEYS as FLUME_KEYS
from jaxmps.cases.flume import build_solitary_wave, default_stroke, paddle_stroke
from jaxmps.cases.probes import (
    BodyShape,
    LoadProfile,
    ParticlePressure,
    PressureProfile,
    StructureForce,
    TipDisplacement,
    sensor_weights,
)
from jaxmps.cases.registry import CaseSpec, Geometry, SolidSpec, register, table_rows, wall_layers
from jaxmps.core.constants import G
from jaxmps.core.params import PARAM_SPECS
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError, Key
from jaxmps.solid.beam import cantilever_theory, plate_mode, plate_theory
from jaxmps.solid.coupling import COUPLINGS
from jaxmps.solid.elastic import RE_SOLID, Plane, rectangle

SOLID_KEYS: dict[str, Key] = {
    "solid_dx": Key(0.005, lo=0.0, hi=1.0, open_lo=True, units="m",
                    description="solid particle spacing (about 10 across a beam's thickness)"),
    "plane": Key("strain", type="str", choices=tuple(Plane),
                   description="plane strain or plane stress"),
    "solid_cfl": Key(0.4, lo=0.0, hi=1.0, open_lo=True,
                     description="elastic sub-step Courant number dt_s c_p / solid_dx (sets the "
                                 "sub-step count; stable up to 1.0)"),
}


def _across(thickness: float, ds: float, what: str) -> tuple[int, float]:
    """(particles across ``thickness``, the spacing that fits them exactly), m.

    Raises:
      ConfigError: fewer than two particles across (the correction matrix needs two)."""
    n = int(round(thickness / ds))
    if n < 2:
        raise ConfigError(f"solid_dx={ds:g} m gives {n} particle(s) across the {thickness:g} m "
                          f"{what}: need at least 2 (10 for ~2 % accuracy)")
    return n, thickness / n


def _value(s, name: str, default: float | None = None) -> float:
    """A Params leaf's value for a case: the user's, else ``default``, else the global default."""
    if s[name] is not None:
        return s[name]
    return PARAM_SPECS[name].default if default is None else default


def _solid(ref, fixed, ds, start, attach, s, coupling, solid_only, velocity=None) -> SolidSpec:
    """The body's spec for ``make_case``."""
    return SolidSpec(ref=ref, fixed=fixed, ds=ds, start=start, stop=start + len(attach),
                     attach=attach, velocity=velocity, plane=s["plane"], coupling=coupling,
                     solid_only=solid_only, cfl=s["solid_cfl"])


# ------------------------------------------------------------------------------------------------
# solid-only cases

def _solid_only(ref, fixed, ds, s, probes, info, velocity=None, params=None) -> Geometry:
    lo = ref.min(axis=0) - 0.5 * np.ptp(ref, axis=0).max() - 10 * ds
    hi = ref.max(axis=0) + 0.5 * np.ptp(ref, axis=0).max() + 10 * ds
    kind = np.full(len(ref), Kind.STRUCTURE, np.int8)
    solid = _solid(ref, fixed, ds, 0, ref, s, "conservative", True, velocity)
    return Geometry(ref, kind, tuple(probes), tuple(lo), tuple(hi), 0.0, info,
                    params=params or {}, solid=solid, l0=ds)


def _end_column(ref, x):
    return tuple(int(i) for i in np.nonzero(np.isclose(ref[:, 0], x))[0])


def build_cantilever(s) -> Geometry:
    L, T = s["length"], s["thickness"]
    n_across, ds = _across(T, s["solid_dx"], "thickness")
    n_clamp = int(math.ceil(RE_SOLID))
    ref = rectangle(-n_clamp * ds, -T / 2, L + n_clamp * ds, T, ds)
    fixed = ref[:, 0] < 0
    tip = _end_column(ref, ref[:, 0].max())
    params = {}
    if s["E"] is None:  # E giving a tip deflection of 1 % of L
        nu, rho = _value(s, "poisson"), _value(s, "rho_s")
        Ep = 1.5 * rho * G * L**3 / (0.01 * T**2)
        params["E"] = Ep * (1 - nu**2) if s["plane"] == "strain" else Ep
    probes = [TipDisplacement("tip_displacement", tip, description=(
        f"mean displacement of the free-end column ({len(tip)} solid particles, the centreline "
        f"tip), m"))]
    info = {"solid_dx_built": ds, "n_across": n_across, "clamp_columns": n_clamp,
            "n_solid": len(ref)}
    return _solid_only(ref, fixed, ds, s, probes, info, params=params)


def build_oscillating_plate(s) -> Geometry:
    L, T = s["length"], s["thickness"]
    n_across, ds = _across(T, s["solid_dx"], "plate")
    n_clamp = int(round(0.25 * L / ds))  # clamped over an extra L/4 (Gray et al.)
    ref = rectangle(-n_clamp * ds, -T / 2, L + n_clamp * ds, T, ds)
    fixed = ref[:, 0] < 0
    E, nu, rho = _value(s, "E", 2.0e6), _value(s, "poisson", 0.3975), _value(s, "rho_s")
    th = plate_theory(L, T, E, nu, rho, s["V_f"])
    vel = np.zeros_like(ref)
    vel[:, 1] = np.where(fixed, 0.0, s["V_f"] * th["c0"] * plate_mode(np.maximum(ref[:, 0], 0), L))
    tip = _end_column(ref, ref[:, 0].max())
    probes = [TipDisplacement("tip_displacement", tip, description=(
        "mean displacement of the free-end column (the centreline tip), m"))]
    info = {"solid_dx_built": ds, "n_across": n_across, "n_solid": len(ref), **{
        f"theory_{k}": v for k, v in th.items()}}
    params = {"E": E, "poisson": nu, "rho_s": rho}
    if s["gz"] is None:
        params["gz"] = 0.0  # the plate vibrates freely, without gravity
    return _solid_only(ref, fixed, ds, s, probes, info, velocity=vel, params=params)


# ------------------------------------------------------------------------------------------------
# fluid-structure cases

def _structure(s, l0, face_x, base_z, width, height, clamp, fixed_side: str, ds,
               start: int, coupling: str, image_x=None):
    """Solid particles, fixed mask and fluid-lattice image of a rectangular body.

    The body's physical box is [face_x, face_x + width] x [base_z - clamp, base_z + height]
    (clamp below the base, ``fixed_side="bottom"``) or [base_z, base_z + height + clamp]
    (clamped above, ``"top"``). Its fluid-lattice image: the lattice nodes inside the box, or in
    the columns ``image_x`` (m) when given (a body whose thickness is not a whole number of
    fluid spacings keeps its true thickness in the solid; the fluid sees whole columns)."""
    n_across, ds = _across(width, ds, "structure")
    n_clamp = max(int(math.ceil(RE_SOLID)), int(math.ceil(clamp / ds - 1e-9)))
    z0 = base_z - n_clamp * ds if fixed_side == "bottom" else base_z
    ref = rectangle(face_x, z0, width, height + n_clamp * ds, ds)
    fixed = ref[:, 1] < base_z if fixed_side == "bottom" else ref[:, 1] > base_z + height
    top = z0 + height + n_clamp * ds
    if image_x is None:
        i = np.arange(int(math.ceil(face_x / l0 - 1e-9)),
                      int(math.floor((face_x + width) / l0 + 1e-9)) + 1)
        image_x = i[(i * l0 > face_x + 1e-9) & (i * l0 < face_x + width - 1e-9)] * l0
    j = np.arange(int(math.ceil(z0 / l0 - 1e-9)), int(math.floor(top / l0 + 1e-9)) + 1)
    X, Z = np.meshgrid(np.asarray(image_x, float), j * l0, indexing="ij")
    image = np.stack([X.ravel(), Z.ravel()], axis=1)
    if len(image) == 0:
        raise ConfigError(f"the {width:g} m structure is thinner than the fluid spacing dx={l0:g} m")
    return _solid(ref, fixed, ds, start, image, s, coupling, False), {
        "solid_dx_built": ds, "n_across": n_across, "n_solid": len(ref),
                          "n_structure_image": len(image), "clamp_rows": n_clamp}


def _structure_probes(solid, base_z, z_sensor):
    ref, fixed, image, start, ds = solid.ref, solid.fixed, solid.attach, solid.start, solid.ds
    face_col = np.nonzero(np.isclose(image[:, 0], image[:, 0].min()))[0]
    face_col = face_col[np.argsort(image[face_col, 1])]
    wet = face_col[image[face_col, 1] > base_z - 1e-9]
    k = int(wet[np.argmin(np.abs(image[wet, 1] - (base_z + z_sensor)))])
    probes = [ParticlePressure("structure_pressure", (start + k,), description=(
        f"seaward-face structure particle #{start + k} at z = {image[k, 1]:.4f} m, "
        f"{z_sensor:g} m above the base (target), raw"))]
    kk, wts = sensor_weights(image[wet, 1], base_z + z_sensor, 0.01)
    probes.append(ParticlePressure(
        "structure_pressure_avg", tuple(int(start + wet[q]) for q in kk),
        weights=tuple(float(w) for w in wts), description=(
            "seaward-face pressure averaged over 0.01 m of face height around the sensor "
            "(the study's 0.1 s time average: apply analysis.moving_average(t, p, 0.1))")))
    probes.append(StructureForce("Fw", "fluid", 0, description=(
        "horizontal force of the fluid on the structure, summed pair by pair on the fluid side")))
    probes.append(StructureForce("Fs", "structure", 0, description=(
        "horizontal force received by the structure's solid particles")))
    top = tuple(int(q) for q in np.nonzero(np.isclose(ref[:, 1], ref[:, 1].max()))[0])
    probes.append(TipDisplacement("tip_displacement", top, description=(
        "mean displacement of the structure's top row (dx, dz), m")))
    probes.append(PressureProfile("Pw_profile", tuple(int(start + q) for q in wet), description=(
        "Pw(z): seaward-face pressure of the structure particles at z = "
        + ",".join(f"{z:.4f}" for z in image[wet, 1]) + " m")))
    rows_z = np.unique(np.round(ref[:, 1], 12))
    row = np.searchsorted(rows_z, np.round(ref[:, 1], 12))
    row = np.where(fixed, len(rows_z), row)
    probes.append(LoadProfile("Ps_profile", tuple(int(r) for r in row), len(rows_z), ds,
                              description=("Ps(z): horizontal load received per unit height at "
                                           "solid rows z = " + ",".join(f"{z:.4f}" for z in rows_z)
                                           + " m (0 on clamped rows)")))
    face = np.nonzero(np.isclose(ref[:, 0], ref[:, 0].min()) & ~fixed)[0]
    face = face[np.argsort(ref[face, 1])]
    probes.append(BodyShape("shape", tuple(int(q) for q in face), description=(
        "positions of the seaward-face column of solid particles, bottom to top, m")))
    return probes, {"structure_pressure_slot": start + k, "Pw_z": image[wet, 1].tolist(),
                    "Ps_z": rows_z.tolist()}


REEF_KEYS: dict[str, Key] = {
    **{k: v for k, v in FLUME_KEYS.items()},
    "flume_length": Key(5.0, lo=-1000.0, hi=1000.0, units="m", description="paddle rest face (x = 0) to end wall"),
    "bottom": Key("reef", type="str", choices=("flat", "reef"), description="flat bed or a reef"),
    "H": Key(0.07, lo=-100.0, hi=100.0, units="m", description="target solitary-wave height (goring / rayleigh laws)"),
    "gauges": Key((1.0, 3.0), type="floats", lo=-1000.0, hi=1000.0, units="m",
                  description="wave gauges gauge_<i> at these x (m from the paddle's rest face)"),
    "structure_x": Key(4.0, lo=-1000.0, hi=1000.0, units="m", description="seaward face of the structure"),
    "structure_height": Key(0.30, lo=0.0, hi=100.0, open_lo=True, units="m",
                             description="structure height above the reef"),
    "structure_thickness": Key(0.05, lo=0.0, hi=100.0, open_lo=True, units="m", description="structure thickness"),
    "coupling": Key("conservative", type="str", choices=tuple(COUPLINGS),
                    description="fluid-structure coupling: pairwise conservative, or the study's -V grad p"),
    "settle": Key(0.3, lo=0.0, hi=100.0, units="s",
                  description="pre-load the structure by its own weight: damped relaxation for this "
                              "long before t = 0 (0 = start unstressed)"),
    **SOLID_KEYS,
}


def build_reef_fsi(s) -> Geometry:
    l0, L = s["dx"], s["flume_length"]
    xs, T, Hs = s["structure_x"], s["structure_thickness"], s["structure_height"]
    nw, nd = wall_layers(s)
    layers = nw + nd
    if s["bottom"] == "reef":
        z_bed = boundaries.reef_bed(s["reef_toe"], s["reef_slope"], s["reef_rise"])
    else:
        def z_bed(x):
            return np.zeros_like(np.asarray(x, float))
    # the wetted face: half a spacing in front of the first lattice column of the body
    col0 = int(math.floor(xs / l0 + 0.5 + 1e-9))
    n_cols = max(1, int(round(T / l0)))
    face = (col0 - 0.5) * l0
    if face <= 0 or face + n_cols * l0 >= L - l0:
        raise ConfigError(f"structure_x={xs:g} m with thickness {T:g} m is outside the flume "
                          f"(0, {L:g}) m: place the structure inside it, clear of the end wall")
    # the paddle's travel: the flume's own stroke of the law (its default A when unset)
    stroke = paddle_stroke({**s, "A": s["A"] if s["A"] is not None else default_stroke(s["H"], s["h"])[0]},
                     s["H"], s["h"])
    if face <= stroke + 4 * l0:
        raise ConfigError(f"structure_x={xs:g} m intersects the paddle's travel (stroke "
                          f"{stroke:.3f} m): move the structure further from the wave-maker")
    bed_face = float(np.max(z_bed(np.array([face, face + n_cols * l0]))))
    if np.ptp(z_bed(np.linspace(face, face + n_cols * l0, 5))) > 1e-9:
        raise ConfigError(f"structure_x={xs:g} m puts the structure on the reef slope: stand it "
                          f"on a flat bed (x <= toe or x >= toe + rise / slope)")
    base = bed_face + 0.5 * l0  # physical bed: half a spacing above the first wall layer
    x_lo_img, x_hi_img = col0 * l0 - 0.5 * l0, (col0 + n_cols - 1) * l0 + 0.5 * l0

    def exclude(x, z):  # the structure's columns, from the bottom of the bed layers up
        return (x > x_lo_img) & (x < x_hi_img) & (z > bed_face - layers * l0)

    geo = build_solitary_wave(s, exclude=exclude)
    # the structure's slots go before the flume's trailing dummies, which then stay last (no
    # neighbour-table row); every slot the flume's probes name lies before them
    start = table_rows(geo.kind) or len(geo.kind)
    solid, info = _structure(s, l0, face, base, T, Hs, layers * l0 - 0.5 * l0,
                             "bottom", s["solid_dx"], start, s["coupling"],
                             image_x=(col0 + np.arange(n_cols)) * l0)
    image = solid.attach
    # damping rate twice the first bending frequency in vacuum (critical for that mode)
    f1 = cantilever_theory(Hs, T, _value(s, "E"), _value(s, "poisson"), _value(s, "rho_s"),
                           s["plane"])["frequency"]
    solid = dataclasses.replace(solid, settle=s["settle"], settle_damping=4 * math.pi * f1)
    probes, pinfo = _structure_probes(solid, base, 0.02)
    pos = np.concatenate([geo.position[:start], image, geo.position[start:]])
    kind = np.concatenate([geo.kind[:start], np.full(len(image), Kind.STRUCTURE, np.int8),
                           geo.kind[start:]])
    geo.info.update(info)
    geo.info.update(pinfo)
    geo.info.update({"structure_face": face, "structure_base": base, "image_columns": n_cols})
    return Geometry(pos, kind, geo.probes + tuple(probes), geo.domain_lo, geo.domain_hi,
                    geo.speed_scale, geo.info, motions=geo.motions, params=geo.params, solid=solid)


GATE_KEYS: dict[str, Key] = {
    "tank_width": Key(0.5, lo=0.0, hi=100.0, open_lo=True, units="m", description="tank length"),
    "tank_height": Key(0.2, lo=0.0, hi=100.0, open_lo=True, units="m", description="wall height"),
    "column_width": Key(0.1, lo=0.0, hi=100.0, open_lo=True, units="m", description="water column width"),
    "column_height": Key(0.14, lo=0.0, hi=100.0, open_lo=True, units="m", description="water column height"),
    "gate_length": Key(0.079, lo=0.0, hi=100.0, open_lo=True, units="m", description="free length of the gate"),
    "gate_thickness": Key(0.005, lo=0.0, hi=100.0, open_lo=True, units="m", description="gate thickness"),
    "coupling": Key("conservative", type="str", choices=tuple(COUPLINGS), description="fluid-structure coupling"),
    **SOLID_KEYS,
    "solid_dx": Key(0.001, lo=0.0, hi=1.0, open_lo=True, units="m", description="solid particle spacing"),
}


def build_elastic_gate(s) -> Geometry:
    """Antoci, Gallati & Sibilla (2007): water column behind a rubber gate clamped at the top.

    Reservoir x in [0, column_width] (physical faces on the lattice convention of
    :mod:`jaxmps.boundaries`), the gate's wetted face at the column's right edge, its free end
    on the floor face, clamped above ``gate_length``; a rigid wall continues above the clamp."""
    l0 = s["dx"]
    w, th, cw, ch = s["tank_width"], s["tank_height"], s["column_width"], s["column_height"]
    gl, gt = s["gate_length"], s["gate_thickness"]
    if cw + gt > w - 2 * l0:
        raise ConfigError(f"column_width + gate_thickness = {cw + gt:g} m does not fit the tank")
    if ch > th or gl > th:
        raise ConfigError("column_height and gate_length must be below tank_height")
    nw, nd = wall_layers(s)
    layers = nw + nd
    wall, kinds = boundaries.open_tank(w, th, l0, nw, nd)
    fluid = boundaries.fluid_block(0.0, 0.0, cw, ch, l0)
    face = boundaries.nodes(cw, l0) * l0 + 0.5 * l0
    base = 0.5 * l0
    start = len(fluid)
    solid, info = _structure(s, l0, face, base, gt, gl, 3 * s["solid_dx"], "top",
                             s["solid_dx"], start, s["coupling"])
    image = solid.attach
    top_img = image[:, 1].max()
    cols = np.unique(image[:, 0])
    zs = np.arange(int(round(top_img / l0)) + 1, boundaries.nodes(th, l0) + 1) * l0
    upper = np.stack(np.meshgrid(cols, zs, indexing="ij"), -1).reshape(-1, 2)
    # slots: fluid, structure image (contiguous), tank walls and the rigid wall above the clamp,
    # the tank's dummies (last: no neighbour-table row)
    rigid, rkinds = boundaries.walls_first(
        np.concatenate([wall, upper]), np.concatenate([kinds, np.full(len(upper), Kind.WALL, np.int8)]))
    pos = np.concatenate([fluid, image, rigid])
    kind = np.concatenate([np.full(len(fluid), Kind.FLUID, np.int8),
                           np.full(len(image), Kind.STRUCTURE, np.int8), rkinds])
    ref = solid.ref
    free_end = tuple(int(q) for q in np.nonzero(np.isclose(ref[:, 1], ref[:, 1].min()))[0])
    probes = [TipDisplacement("tip_displacement", free_end, description=(
        "mean displacement of the gate's free-end row (dx, dz), m")),
        StructureForce("Fw", "fluid", 0, description="horizontal fluid force on the gate, fluid side"),
        StructureForce("Fs", "structure", 0, description="horizontal force received by the gate")]
    lo = (-(layers + 1) * l0, -(layers + 1) * l0)
    hi = (w + (layers + 1) * l0, th + 0.5)
    info.update({"gate_face": face})
    return Geometry(pos, kind, tuple(probes), lo, hi, 2 * math.sqrt(G * ch), info, solid=solid)


register(
    CaseSpec(
        "cantilever", "elastic beam clamped at one end, released under gravity (no fluid)",
        {"length": Key(0.30, lo=0.0, hi=100.0, open_lo=True, units="m", description="free length L"),
         "thickness": Key(0.05, lo=0.0, hi=100.0, open_lo=True, units="m", description="thickness"),
         **SOLID_KEYS},
        build_cantilever, dt=1e-3, t_end=1.0, dx_ref=1e-12),
    CaseSpec(
        "oscillating_plate", "Gray et al. (2001) plate released with its first mode's velocity (no fluid)",
        {"length": Key(0.2, lo=0.0, hi=100.0, open_lo=True, units="m", description="free length L"),
         "thickness": Key(0.02, lo=0.0, hi=100.0, open_lo=True, units="m", description="thickness H"),
         "V_f": Key(0.05, lo=0.0, hi=1.0, description="initial velocity amplitude over c0"),
         **SOLID_KEYS, "solid_dx": Key(0.002, lo=0.0, hi=1.0, open_lo=True, units="m",
                                       description="solid particle spacing")},
        build_oscillating_plate, dt=1e-3, t_end=1.0, dx_ref=1e-12),
    CaseSpec(
        "reef_fsi", "the study's elastic structure on the reef, hit by a solitary wave",
        REEF_KEYS, build_reef_fsi, dt=1e-3, t_end=5.0, dx_ref=0.01),
    CaseSpec(
        "elastic_gate", "Antoci et al. (2007) dam break through a rubber gate",
        # dt 5e-5 s at dx 0.0025 (scaled with dx): at 1e-4 s a fluid particle exceeds Courant 1 at
        # t = 0.33 s; the tip curves at 1e-4 and 5e-5 agree to 1 mm up to then (measured)
        GATE_KEYS, build_elastic_gate, dt=5e-5, t_end=0.4, dx_ref=0.0025,
        # the jet through the gate runs into the open channel and splashes: splash leaving the
        # domain becomes ghosts (counted), as in the dam break
        defaults={"E": 12.0e6, "poisson": 0.4, "rho_s": 1100.0, "dx": 0.0025,
                  "out_of_domain": "remove"}),
)
