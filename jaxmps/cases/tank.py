"""Tank cases: ``hydrostatic`` (water at rest) and ``dam_break`` (the study's 2-D dam break,
after Koshizuka & Oka 1996), on the square lattice of :mod:`jaxmps.cases.boundaries`."""
from __future__ import annotations

import math

import numpy as np

from jaxmps.cases import boundaries
from jaxmps.cases.probes import ColumnHeight, ParticlePressure, SurgeFront, sensor_weights
from jaxmps.cases.registry import CaseSpec, Geometry, domain, nearest, register, wall_layers
from jaxmps.core.constants import G
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError, Key


def _build_hydrostatic(s) -> Geometry:
    l0, w, h = s["dx"], s["tank_width"], s["depth"]
    tank_h = max(s["tank_height"], h)
    nw, nd = wall_layers(s)
    wall, kinds = boundaries.open_tank(w, tank_h, l0, nw, nd)
    fluid = boundaries.fluid_block(0.0, 0.0, boundaries.nodes(w, l0) * l0 - l0, h, l0)
    pos = np.concatenate([fluid, wall])
    kind = np.concatenate([np.full(len(fluid), Kind.FLUID, np.int8), kinds])
    first = np.zeros(len(pos), bool)
    first[len(fluid):] = np.isclose(wall[:, 1], 0.0) & (kinds == Kind.WALL)
    i = nearest(pos, first, (w / 2, 0.0))
    # the middle half of the floor, away from the side walls' corners: a patch mean that
    # averages BP's particle-to-particle pressure spikes (one particle reads 0 half the time)
    patch = tuple(int(k) for k in np.flatnonzero(first & (np.abs(pos[:, 0] - w / 2) <= w / 4 + 1e-9)))
    probes = (ParticlePressure(
        "bottom_pressure", (i,), description=(
            f"first-layer floor wall particle #{i} at x = {pos[i, 0]:.4f} m, z = {pos[i, 1]:.4f} m"
            f" (analytic rho g H = {1000 * G * h:.1f} Pa for rho = 1000)")),
        ParticlePressure(
            "floor_pressure", patch, description=(
                f"mean of the {len(patch)} first-layer floor wall particles at z = 0 with "
                f"|x - {w / 2:g}| <= {w / 4:g} m (the middle half of the floor)")))
    lo, hi = domain(w, tank_h, s, l0, nw + nd)
    return Geometry(pos, kind, probes, lo, hi, math.sqrt(2 * G * h),
                    {"probe_particle": {"bottom_pressure": i, "floor_pressure": list(patch)}})


def _build_dam_break(s) -> Geometry:
    l0 = s["dx"]
    w, th, cw, ch = s["tank_width"], s["tank_height"], s["column_width"], s["column_height"]
    if cw > w - l0:
        raise ConfigError(f"column_width={cw:g} m does not fit the tank (tank_width={w:g} m): "
                          f"need column_width <= tank_width - dx")
    if ch > th:
        raise ConfigError(f"column_height={ch:g} m exceeds tank_height={th:g} m")
    for z in s["sensor_heights"]:
        if not 0.0 <= z <= th:
            raise ConfigError(f"sensor height {z:g} m is outside the right wall [0, {th:g}] m")
    if boundaries.nodes(cw, l0) < 1 or boundaries.nodes(ch, l0) < 1:
        raise ConfigError(f"dx={l0:g} m is too coarse for a {cw:g} x {ch:g} m column")
    nw, nd = wall_layers(s)
    wall, kinds = boundaries.open_tank(w, th, l0, nw, nd)
    fluid = boundaries.fluid_block(0.0, 0.0, cw, ch, l0)
    pos = np.concatenate([fluid, wall])
    kind = np.concatenate([np.full(len(fluid), Kind.FLUID, np.int8), kinds])
    right = np.zeros(len(pos), bool)
    right[len(fluid):] = np.isclose(wall[:, 0], boundaries.nodes(w, l0) * l0) & (kinds == Kind.WALL)
    probes, chosen = [], {}
    col = np.nonzero(right & (pos[:, 1] > -0.5 * l0))[0]  # the wall face, not the floor below it
    col = col[np.argsort(pos[col, 1])]
    for name, z in [("wall_pressure", 0.02)] + [
            (f"wall_pressure_{i + 1}", z) for i, z in enumerate(s["sensor_heights"])]:
        if s["sensor_size"] is None or name == "wall_pressure":
            i = nearest(pos, right, (w, z))
            chosen[name] = i
            probes.append(ParticlePressure(name, (i,), description=(
                f"first-layer right-wall particle #{i} at z = {pos[i, 1]:.4f} m (target {z:g} m)")))
            continue
        k, wts = sensor_weights(pos[col, 1], z, s["sensor_size"])
        idx = tuple(int(j) for j in col[k])
        chosen[name] = list(idx)
        probes.append(ParticlePressure(name, idx, weights=tuple(float(x) for x in wts),
                                       description=(
            f"sensor at z = {z:g} m, face {s['sensor_size']:g} m: linear interpolation of the "
            f"first-layer right-wall pressure, averaged over the face ({len(idx)} particles)")))
    probes.append(SurgeFront("front", 0.0, 0.0, band=1.5 * l0, description=(
        "largest x of a fluid particle within 1.5 dx of the floor having >= 2 fluid neighbours "
        "within the PND radius, from the left wall line")))
    probes.append(ColumnHeight("column_height", 0.0, 0.0, band=1.5 * l0, description=(
        "largest z of a fluid particle within 1.5 dx of the left wall having >= 2 fluid "
        "neighbours, above the floor line")))
    lo, hi = domain(w, th, s, l0, nw + nd)
    # speed scale: the Ritter surge-front speed 2 sqrt(g H), the fastest flow of a dam break
    return Geometry(pos, kind, tuple(probes), lo, hi, 2 * math.sqrt(G * ch),
                    {"probe_particle": chosen})


register(
    CaseSpec(
        "hydrostatic", "water at rest in a 0.5 m tank: PPE and wall check, noise at rest",
        {"tank_width": Key(0.5, lo=0.0, hi=100.0, open_lo=True, units="m", description="tank width"),
         "depth": Key(0.5, lo=0.0, hi=100.0, open_lo=True, units="m", description="water depth H"),
         "tank_height": Key(0.6, lo=0.0, hi=100.0, open_lo=True, units="m", description="wall height")},
        _build_hydrostatic, dt=1e-3, t_end=2.0),
    CaseSpec(
        "dam_break", "the study's 2D dam break: 0.4 x 0.8 m column in a 1 x 1 m tank",
        {"tank_width": Key(1.0, lo=0.0, hi=100.0, open_lo=True, units="m", description="tank length"),
         "tank_height": Key(1.0, lo=0.0, hi=100.0, open_lo=True, units="m", description="wall height"),
         "column_width": Key(0.4, lo=0.0, hi=100.0, open_lo=True, units="m", description="water column width"),
         "column_height": Key(0.8, lo=0.0, hi=100.0, open_lo=True, units="m", description="water column height"),
         "sensor_heights": Key((), type="floats", lo=0.0, hi=100.0, units="m",
                               description="extra right-wall probes wall_pressure_<i> at these heights"),
         "sensor_size": Key(None, lo=0.0, hi=1.0, units="m",
                            description="face of the wall_pressure_<i> sensors: the wall pressure "
                                        "interpolated linearly between wall particles and averaged "
                                        "over the face (0 = point sensor; default: nearest particle)")},
        # dt = 1e-3 s (the study's) up to dx = 0.02, halved at the study's dx = 0.01 where the
        # impact jet reaches Courant numbers > 1 at 1e-3 s. The run-up jet overtops the 1 m wall
        # at dx = 0.01 (t > 0.6 s): splash leaving the open tank becomes ghosts, counted.
        _build_dam_break, dt=1e-3, t_end=1.0, dx_ref=0.02,
        defaults={"out_of_domain": "remove", "domain_margin": 2.0}),
)
