"""The runup beaches: geometry against the benchmarks' descriptions, the smooth bed's number
density, the shoreline and runup probes at rest, and a table-driven paddle in the compiled step."""
import numpy as np
import pytest

import jaxmps
from jaxmps.analysis import runup
from jaxmps.cases import beach, boundaries
from jaxmps.cases.probes import bed_level
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError
from jaxmps.motion.table import load_table

DX = 0.04  # every case here: one coarse configuration


@pytest.fixture(scope="module")
def plane():
    return jaxmps.make_case("plane_beach", dx=DX)


def test_plane_beach_geometry_is_synolakis_canonical_beach(plane):
    """Depth d on the flat part, toe at flume_length, still shoreline X0 = d cot beta beyond it,
    no fluid below the bed line or nearer than the clearance, every fluid particle below the
    still level, and the incident gauge on the flat bed."""
    s = plane.settings
    h, toe, cot = s["depth_built"], s["toe"], s["slope"]
    assert h == pytest.approx(0.16)
    assert s["shore_x"] == pytest.approx(toe + h * cot, rel=1e-12)
    assert s["incident_x"] < toe
    x = np.asarray(plane.state.position)
    k = np.asarray(plane.state.kind)
    f = x[k == Kind.FLUID]
    clear = beach.bed_clearance(f[:, 0], f[:, 1], s["bed_x"], s["bed_z"])
    assert clear.min() >= beach.FLUID_CLEARANCE * DX - 1e-12
    assert f[:, 1].max() <= h + 1e-12
    # the still water's edge lies within a spacing (vertically) of the shoreline
    assert abs(bed_level(f[:, 0].max(), s["bed_x"], s["bed_z"]) - h) < 1.5 * DX


def test_the_layers_along_a_slope_give_the_flat_floors_number_density():
    """A wall particle of the first layer mid-slope has the same number of wall neighbours within
    the PND radius as one of a flat floor (the layers are the square lattice rotated), while a
    staircase of the same slope would not be smooth; and no two bed particles are closer than
    l0/2, also at the slope breaks."""
    l0, nw, nd = 0.01, 2, 2
    bx, bz = (-1.0, 0.0, 1.0, 2.0), (0.0, 0.0, 1.0 / 19.85, 1.0 / 19.85 + 1.0 / 13.0)
    pos, kinds = boundaries.bed_layers(bx, bz, (-0.5, 1.9), l0, nw, nd)
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 0.5 * l0 - 1e-12
    count = np.sum(d < 2.1 * l0, axis=1)

    def first_layer_near(x):
        m = (kinds == Kind.WALL) & (np.abs(pos[:, 1] - bed_level(pos[:, 0], bx, bz)) < 1e-9)
        return int(np.argmin(np.where(m, np.abs(pos[:, 0] - x), np.inf)))

    flat, slope = count[first_layer_near(-0.3)], count[first_layer_near(0.5)]
    assert flat == slope


def test_the_shoreline_and_runup_read_the_still_beach(plane):
    """At rest: runup 0, shoreline at its recorded rest reading, within a few spacings (along the
    slope) of the still shoreline X0."""
    s = plane.settings
    pr = {p.name: p for p in plane.probes}
    assert float(pr["runup"](plane.state, plane.cfg)) == pytest.approx(0.0, abs=1e-12)
    x_s = float(pr["shoreline"](plane.state, plane.cfg))
    assert x_s == pytest.approx(s["shore_rest"], abs=1e-9)
    assert abs(x_s - s["shore_x"]) < 1.5 * DX * s["slope"]


def test_composite_beach_bed_and_gauges_follow_the_usace_flume():
    """Still depth at every gauge of Briggs et al. (1995) within one spacing of the published one
    (the lattice rounds the depth), case B's gauge 4 at 14.06 m, the wall at 23.23 m."""
    case = jaxmps.make_case("composite_beach", dx=0.04, case="B")
    s = case.settings
    lay = beach.composite_layout()
    h = s["depth_built"]
    for name, x in s["gauge_x"].items():
        key = f"G{name}B" if name == "4" else f"G{name}"
        x_ref, depth = lay["gauges"][key]
        assert x == pytest.approx(x_ref)
        assert h - bed_level(x, s["bed_x"], s["bed_z"]) == pytest.approx(depth, abs=0.04)
    assert s["wall_x"] == pytest.approx(23.23)
    assert "wall_runup" in {p.name for p in case.probes}


def test_bad_beach_input_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="paddle_file"):
        jaxmps.make_case("plane_beach", dx=DX, paddle_law="table")
    with pytest.raises(ConfigError, match="paddle_file is read by paddle_law=table only"):
        jaxmps.make_case("plane_beach", dx=DX, paddle_file="x.csv")
    with pytest.raises(ConfigError, match="A is read by paddle_law="):
        jaxmps.make_case("plane_beach", dx=DX, A=0.1)
    with pytest.raises(ConfigError, match="paddle_H is set by the beach"):
        jaxmps.make_case("plane_beach", dx=DX, paddle_H=0.05)
    with pytest.raises(ConfigError, match="beyond the flat bed"):
        jaxmps.make_case("plane_beach", dx=DX, flume_length=0.2)
    f = tmp_path / "moving.csv"
    f.write_text("t,x\n" + "\n".join(f"{0.1 * i:.1f},{0.01 * i * i:.4f}" for i in range(10)))
    with pytest.raises(ConfigError, match="while the paddle moves"):
        jaxmps.make_case("plane_beach", dx=DX, paddle_law="table", paddle_file=str(f), paddle_time_offset=0.5)
    with pytest.raises(ConfigError, match="breaking limit"):
        jaxmps.make_case("plane_beach", dx=DX, H=0.13)
    with pytest.raises(ConfigError, match="incident_gauge"):
        jaxmps.make_case("plane_beach", dx=DX, incident_gauge=50.0)


def test_a_table_paddle_moves_the_wall_particles_along_the_record(tmp_path):
    """In the compiled step the paddle's wall particles follow the spline of a measured record
    (a 5 cm half-cosine stroke in 0.4 s written in cm with a time offset) to round-off, the still
    beach away from it stays at rest (runup 0), and no particle crosses the paddle."""
    t = 10.0 + np.linspace(0.0, 0.6, 31)
    x = np.where(t < 10.4, 2.5 * (1 - np.cos(np.pi * (t - 10.0) / 0.4)), 5.0)
    f = tmp_path / "paddle.csv"
    f.write_text("# test record\ntime,disp\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t, x)))
    case = jaxmps.make_case("plane_beach", dx=DX, paddle_law="table", paddle_file=str(f),
                            paddle_units="cm", paddle_time_offset=10.0)
    run = jaxmps.simulate(case, t_end=0.5, keep_frames=True)
    law = load_table(str(f), None, 10.0, "cm")
    tp, xp = run.probes["paddle_x"]
    ref = np.array([float(law.position(np.float64(s), None)) for s in tp]) - x[0] / 100
    np.testing.assert_allclose(xp, ref, atol=1e-9)
    assert xp[-1] == pytest.approx(0.05, abs=1e-6)
    assert np.max(run.probes["runup"][1]) < 0.05 * DX  # the tip settles by ~0.003 dx
    fluid = run.kind == Kind.FLUID
    assert np.min(run.frames["position"][-1][fluid, 0]) > xp[-1]


def test_runup_law_and_lab_trend():
    """The non-breaking law (Synolakis 1987) at H/d = 0.0185 is 0.0861; the lab points' trend
    there matches the four lab points at H/d 0.018-0.019 (R/d 0.074-0.078) within 5 %, 12 % below
    the law as the data are; at H/d = 0.3 (breaking) it is about 0.54, half the law's extension."""
    assert float(runup.runup_law(0.0185)) == pytest.approx(0.0861, abs=5e-5)
    trend, scatter = runup.lab_trend(np.array([0.0185, 0.3]))
    lab = runup.lab_runup()
    near = lab[(lab[:, 0] >= 0.018) & (lab[:, 0] <= 0.019), 1]
    assert len(near) == 4 and trend[0] == pytest.approx(near.mean(), rel=0.05)
    assert 0.45 < trend[1] < 0.65 and scatter[1] < 0.1
    assert trend[1] < 0.6 * float(runup.runup_law(0.3))
    assert runup.bp4_origin(0.0185) == pytest.approx(19.85 + np.arccosh(np.sqrt(20)) / np.sqrt(0.75 * 0.0185))


def test_surface_and_gauge_readings():
    """The surface of a block is its top row; an isolated particle above it is splash; a gauge
    record shifted by 0.3 s reads an arrival error of 0.3 s and no peak error; a wave under three
    times the model's still-water noise is not resolved."""
    l0 = 0.01
    i, j = np.meshgrid(np.arange(50), np.arange(10), indexing="ij")
    p = np.stack([i.ravel() * l0, j.ravel() * l0], 1)
    p = np.concatenate([p, [[0.25, 0.5]]])
    z = runup.surface(p, np.ones(len(p), bool), l0, np.arange(0.0, 0.5, 0.02) - 0.005, 2.1)
    np.testing.assert_allclose(z, 0.09)
    t = np.linspace(0.0, 10.0, 2001)
    eta = 0.05 / np.cosh(2.0 * (t - 5.0)) ** 2
    g = runup.gauge_readings(t + 0.3, eta, t, eta)
    assert g["arrival_error"] == pytest.approx(0.3, abs=0.01)
    assert g["peak_error"] == pytest.approx(0.0, abs=1e-9)
    assert g["rmse"] > 0.0 and g["resolved"]
    # a model gauge whose still water moves by 0.02 m (sd) cannot resolve a 0.05 m wave
    wobble = 0.02 * np.sqrt(2.0) * np.sin(2 * np.pi * 1.3 * t)
    g = runup.gauge_readings(t, eta + wobble, t, eta)
    assert g["noise"] == pytest.approx(0.02, rel=0.1) and not g["resolved"]
    # a reflection 4 s later and twice as high is not the first wave, in either record
    both = eta + 0.1 / np.cosh(2.0 * (t - 9.0)) ** 2
    g = runup.gauge_readings(t, 0.8 * both, t, both)
    assert g["lab_peak"] == pytest.approx(0.05, rel=1e-3) and g["lab_peak_time"] == pytest.approx(5.0, abs=0.01)
    assert g["peak_error"] == pytest.approx(-0.2, abs=1e-3)


def test_a_wave_below_one_spacing_is_not_compared_with_the_profiles(plane):
    """BP4's non-breaking wave (H/d = 0.0185, 3 mm on d = 0.16 m) at dx 0.04 is 0.07 spacings
    high: its profiles are refused with the spacing they need (H / 5 = 0.6 mm), not matched to
    the surface's noise."""
    from types import SimpleNamespace

    low = runup.profile_readings(SimpleNamespace(settings={**plane.settings, "H_over_d": 0.0185},
                                                frames=None, kind=None))
    assert low["profiles"] == {} and low["t_match"] is None
    assert "below one particle spacing" in low["note"] and "dx <= 0.00059 m" in low["note"]
