"""Elastic solid (jaxmps.elastic) and the structure cases (jaxmps.fsi): mechanics against
energy, rigid motions and beam theory; fluid-structure coupling against momentum balance and
hydrostatics; bad input. Float64 throughout (conftest)."""
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import solver
from jaxmps.analysis import signals
from jaxmps.core.params import make_params
from jaxmps.core.state import Kind
from jaxmps.core.validation import ConfigError
from jaxmps.models.pressure import StepContext
from jaxmps.numerics import operators as ops
from jaxmps.run import driver
from jaxmps.solid import beam as beam_theory
from jaxmps.solid import elastic
from jaxmps.solid.coupling import get_coupling


@pytest.fixture(scope="module")
def beam():
    """A 0.3 x 0.05 m beam, 5 particles across, clamped over three columns (no fluid)."""
    ds = 0.01
    ref = elastic.rectangle(-3 * ds, -0.025, 0.33, 0.05, ds)
    sd = elastic.make_solid_state(ref, ref[:, 0] < 0, ds, ref, jnp.float64)
    model = elastic.SolidModel(ds=ds, start=0, stop=len(ref), n_sub=10)
    prm = make_params(E=1e7, poisson=0.3, rho_s=1000.0, gz=0.0)
    return sd, model, prm


def test_forces_are_minus_energy_gradient_and_pairwise(beam):
    sd, model, prm = beam
    x = sd.position + 2e-4 * jnp.sin(40.0 * sd.position[:, ::-1])  # a non-affine deformation
    a = elastic.internal_acceleration(x, sd, model, prm)
    grad = jax.grad(lambda y: elastic.energy(y, sd.velocity, sd, model, prm))(x)
    ref = -grad / (prm.rho_s * model.ds**2)
    assert float(jnp.max(jnp.abs(a - ref)) / jnp.max(jnp.abs(a))) < 1e-10
    # equal and opposite pair forces: no net force on the body (clamped particles included)
    assert float(jnp.max(jnp.abs(jnp.sum(a, axis=0)))) < 1e-10 * float(jnp.max(jnp.abs(a)))


@pytest.mark.parametrize("angle", [0.0, 0.5])
def test_rigid_motion_gives_zero_stress_and_force(beam, angle):
    sd, model, prm = beam
    c, s = math.cos(angle), math.sin(angle)
    R = jnp.array([[c, -s], [s, c]])
    x = sd.ref @ R.T + jnp.array([0.3, -0.7])  # rotation + translation
    _, E, S = elastic.strain_stress(x, sd, prm)
    a = elastic.internal_acceleration(x, sd, model, prm)
    assert float(jnp.max(jnp.abs(E))) < 1e-12
    assert float(jnp.max(jnp.abs(S))) < 1e-12 * float(prm.E)
    bent = sd.ref + 0.01 * jnp.stack([sd.ref[:, 0] * sd.ref[:, 1], jnp.zeros_like(sd.ref[:, 0])], 1)
    scale = float(jnp.max(jnp.abs(elastic.internal_acceleration(bent, sd, model, prm))))
    assert float(jnp.max(jnp.abs(a))) < 1e-10 * scale  # round-off only


def test_plane_stress_lame_constant(beam):
    _, _, prm = beam
    lam, mu = elastic.lame(prm, "strain")
    lam_s, mu_s = elastic.lame(prm, "stress")
    E, nu = 1e7, 0.3
    assert math.isclose(float(lam), E * nu / ((1 + nu) * (1 - 2 * nu)), rel_tol=1e-12)
    assert math.isclose(float(mu_s), float(mu))
    assert math.isclose(float(lam_s), E * nu / (1 - nu**2), rel_tol=1e-12)  # 2 lam mu/(lam + 2 mu)


@pytest.fixture(scope="module")
def plate_run():
    """Oscillating plate (Gray et al. 2001), 5 particles across, 10 periods (2.6 s), sub-step
    Courant number 0.5 (the period is the same as at 0.3 to 1e-6)."""
    case = jaxmps.make_case("oscillating_plate", solid_dx=0.004, solid_cfl=0.5)
    sm = case.cfg.solid
    h = float(case.params.dt) / sm.n_sub

    @jax.jit
    def run(state, prm):
        def body(s, _):
            s = solver.step(s, prm, case.cfg)
            sd = s.solid
            acc = elastic.internal_acceleration(sd.position, sd, sm, prm)
            v_sync = sd.velocity + 0.5 * h * acc  # symplectic Euler: v lags x by half a sub-step
            tip = jnp.mean(sd.position[jnp.asarray(case.probes[0].indices), 1])
            return s, (elastic.energy(sd.position, v_sync, sd, sm, prm), tip)
        return jax.lax.scan(body, state, None, length=2600)

    _, (en, tip) = run(case.state, case.params)
    return case, np.asarray(en), np.asarray(tip)


def test_free_vibration_conserves_energy(plate_run):
    case, en, _ = plate_run
    e0 = en[0]
    assert e0 > 0
    assert np.max(np.abs(en - e0)) / e0 < 0.01  # issue target: 1 % over 10 periods


def test_oscillating_plate_period(plate_run):
    case, _, tip = plate_run
    t = (np.arange(len(tip)) + 1) * float(case.params.dt)
    o = signals.oscillation(t, tip)
    period = case.settings["theory_period"]
    assert o["periods"] >= 9
    # issue target 5 %; measured -6.6 / -4.3 / -1.2 % at 4 / 5 / 8 particles across
    assert abs(1.0 / o["frequency"] / period - 1) < 0.05


def test_cantilever_against_beam_theory():
    """10 particles across (the cases.md resolution): static deflection (mean over whole periods
    of the release from straight) and first frequency against Euler-Bernoulli; the refinement
    study is benchmarks/validation/validate_elastic.py. The beam is thick (L/T = 6), so EB's deflection is
    short by the shear term (Timoshenko factor 1.032): the deflection is compared with both."""
    case = jaxmps.make_case("cantilever", solid_dx=0.005, E=1e7, solid_cfl=0.5)
    out = driver.rollout(case, case.params, 450, chunk=50)
    t, tip = np.asarray(out["time"]), np.asarray(out["tip_displacement"])[:, 1]
    o = signals.oscillation(t, tip)
    th = beam_theory.cantilever_theory(0.30, 0.05, 1e7, 0.3, 1000.0)
    assert o["periods"] >= 3
    assert abs(o["frequency"] / th["frequency"] - 1) < 0.03
    assert abs(-o["mean"] / th["deflection"] - 1) < 0.05
    assert abs(-o["mean"] / (th["deflection"] * th["timoshenko_factor"]) - 1) < 0.02


def test_cantilever_default_E_gives_one_percent_deflection():
    case = jaxmps.make_case("cantilever", solid_dx=0.01)
    th = beam_theory.cantilever_theory(0.30, 0.05, float(case.params.E), 0.3, 1000.0)
    assert abs(th["deflection"] / 0.30 - 0.01) < 1e-9


def test_gradient_of_tip_with_respect_to_E_matches_finite_differences():
    case = jaxmps.make_case("cantilever", solid_dx=0.01, E=1e7)

    def tip(E):
        out = driver.rollout(case, case.params.replace(E=E), 20, chunk=10)
        return out["tip_displacement"][-1, 1]

    E = jnp.asarray(1e7)
    g = jax.grad(tip)(E)
    step = 1e-5 * E
    fd = (tip(E + step) - tip(E - step)) / (2 * step)
    assert float(g) < 0 or float(g) > 0
    assert abs(float(g) / float(fd) - 1) < 1e-5


# ------------------------------------------------------------------------------------------------
# coupling

@pytest.fixture(scope="module")
def ip2_hydrostatic():
    case = jaxmps.make_case("hydrostatic", dx=0.02, model="ip2")
    return case, jaxmps.simulate(case, t_end=0.5, every=500).state


def _wall_context(case, s, cfg=None):
    """(ctx, fluid, right): the step context of state ``s`` at its positions, the fluid mask and
    the tank's right wall (all its wall layers) as the 'structure'."""
    cfg = cfg or case.cfg
    pairs = ops.make_pairs(s.position, s.nbr, s.active)
    fluid = s.active & (s.kind == Kind.FLUID)
    member = s.active & ((s.kind == Kind.FLUID) | (s.kind == Kind.WALL))
    w_grad = ops.weight(pairs, cfg.re_grad * cfg.l0, member)
    ctx = StepContext(cfg=cfg, prm=case.params, pnd=s.pnd, pnd_prev=s.pnd_prev, pairs=pairs,
                      w_pnd=None, w_grad=w_grad, w_lap=None, n_star=s.pnd,
                      velocity_star=s.velocity, member=member)
    right = member & (s.kind == Kind.WALL) & (s.position[:, 0] > 0.5 - 0.5 * cfg.l0)
    return ctx, fluid, right


def _wall_load(case, s, coupling):
    ctx, fluid, right = _wall_context(case, s)
    grad = case.model.pressure_gradient(ctx, s.pressure)
    force, fw = elastic.fluid_load(ctx, case.model, s.pressure, grad, fluid, right,
                                   get_coupling(coupling))
    return np.asarray(jnp.sum(force, axis=0)), np.asarray(fw), right


def test_conservative_pair_force_equals_wall_pressure_integral(ip2_hydrostatic):
    """Treat the right wall of a tank at rest as the structure: the conservative pair force is
    the face integral of the wall pressure (sum p l0 over the first layer), and both are near
    rho g H^2 / 2; the study's -V grad p (p_hat form) misses most of it (the Fw != Fs effect)."""
    case, s = ip2_hydrostatic
    fs, fw, right = _wall_load(case, s, "conservative")
    assert np.allclose(fs, fw, rtol=1e-12, atol=1e-9)
    x, p = np.asarray(s.position), np.asarray(s.pressure)
    first = np.asarray(right) & np.isclose(x[:, 0], 0.5) & (x[:, 1] > 0)
    traction = p[first].sum() * case.cfg.l0
    assert abs(fw[0] / traction - 1) < 0.03
    H = 0.5 + 0.5 * case.cfg.l0 - 0.5 * case.cfg.l0  # 25 rows of 0.02 m above the bed face
    assert abs(fw[0] / (0.5 * 1000 * 9.81 * H**2) - 1) < 0.2
    fs_study, fw_study, _ = _wall_load(case, s, "study")
    assert np.allclose(fw_study, fw)  # the fluid side is the same
    assert fs_study[0] < 0.3 * fw[0]


def test_conservative_coupling_passes_the_pair_force_through_the_corrective_map():
    """With ``grad_correction`` a fluid particle's gradient is M_i (its pair sum): the structure
    must receive what the fluid feels from it. Pressure on the right wall beside the top rows
    only (zero everywhere else) makes every fluid gradient exactly its pairs with that wall, so
    the wall's total conservative load must equal l0^2 sum_fluid grad p of the model itself
    (without the map it is the uncorrected pair sum, which differs wherever C_i is not the
    identity: at the surface, at the corners, in a disordered fluid)."""
    case = jaxmps.make_case("hydrostatic", dx=0.02, model="ip2", grad_correction=1)
    s = case.state
    ctx, fluid, right = _wall_context(case, s)
    # load the wall beside the top rows, where the surface truncates C_i (C_zz ~ 1/2)
    z_top = jnp.max(jnp.where(fluid, s.position[:, 1], -jnp.inf))
    near_top = jnp.abs(s.position[:, 1] - z_top) < 3 * case.cfg.l0
    s = s.replace(pressure=jnp.where(right & near_top, 1000.0, 0.0))
    grad = case.model.pressure_gradient(ctx, s.pressure)
    vol = case.cfg.l0**2
    felt = vol * np.asarray(jnp.sum(jnp.where(fluid[:, None], grad, 0.0), axis=0))
    force, fw = elastic.fluid_load(ctx, case.model, s.pressure, grad, fluid, right,
                                   get_coupling("conservative"))
    np.testing.assert_allclose(np.asarray(jnp.sum(force, axis=0)), felt, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(np.asarray(fw), felt, rtol=1e-10, atol=1e-9)
    # the check can fail: the pair sum without the map differs from what the fluid feels
    plain, _, _ = _wall_context(case, s, case.cfg.replace(grad_correction=False))
    _, fw_plain = elastic.fluid_load(plain, case.model, s.pressure, grad, fluid, right,
                                     get_coupling("conservative"))
    assert np.linalg.norm(np.asarray(fw_plain) - felt) > 0.05 * np.linalg.norm(felt)


@pytest.fixture(scope="module")
def reef_runs():
    out = {}
    for coupling, settle in (("conservative", 0.3), ("study", 0.0)):
        case = jaxmps.make_case("reef_fsi", dx=0.02, dt=2e-3, model="ip1", coupling=coupling,
                                settle=settle)
        out[coupling] = (case, driver.rollout(case, case.params, 80, chunk=40))
    return out


def test_reef_fsi_runs_and_conservative_forces_balance(reef_runs):
    case, out = reef_runs["conservative"]
    assert int(out["status"][-1]) == 0
    fw, fs = np.asarray(out["Fw"]), np.asarray(out["Fs"])
    assert np.max(np.abs(fw - fs)) < 1e-9 * max(1.0, np.max(np.abs(fw)))
    # still water on both sides: the net horizontal force is small against one side's
    # hydrostatic thrust rho g h^2 / 2 (0.1 m on the reef: 49 N/m)
    assert np.max(np.abs(fw[20:])) < 0.1 * 49.05
    # the structure stands: no horizontal drift of its top beyond a millimetre
    tip = np.asarray(out["tip_displacement"])
    assert np.all(np.isfinite(tip)) and np.max(np.abs(tip[:, 0])) < 1e-3
    # the structure's fluid image follows the solid
    s = case.state
    assert case.kind_counts()["structure"] == case.cfg.solid.stop - case.cfg.solid.start
    assert int(np.sum(np.asarray(s.kind) == Kind.STRUCTURE)) == case.cfg.solid.stop - case.cfg.solid.start


def test_reef_structure_starts_preloaded_by_its_weight(reef_runs):
    """settle > 0: the structure starts at rest, shortened by its own weight like a column with
    free side faces in plane strain (sigma_xx = 0, eps_zz = sigma_zz (1 - nu^2) / E): top
    displacement rho_s g H^2 (1 - nu^2) / (2 E), within 5 %; settle = 0 starts unstressed."""
    case, _ = reef_runs["conservative"]
    sd = case.state.solid
    top = np.asarray(case.probes[[p.name for p in case.probes].index("tip_displacement")].indices)
    dz = float(np.mean(np.asarray(sd.position - sd.ref)[top, 1]))
    E, nu, H = 1.0e6, 0.3, 0.30
    assert float(jnp.max(jnp.abs(sd.velocity))) == 0.0
    assert abs(-dz / (1000 * 9.81 * H**2 / (2 * E / (1 - nu**2))) - 1) < 0.05
    unsettled, _ = reef_runs["study"]
    assert float(jnp.max(jnp.abs(unsettled.state.solid.position - unsettled.state.solid.ref))) == 0.0


def test_reef_fsi_study_coupling_runs_with_imbalance(reef_runs):
    _, out = reef_runs["study"]
    assert int(out["status"][-1]) == 0
    fw, fs = np.asarray(out["Fw"]), np.asarray(out["Fs"])
    assert np.all(np.isfinite(fs)) and np.max(np.abs(fw - fs)) > 1e-6


# ------------------------------------------------------------------------------------------------
# bad input

@pytest.mark.parametrize("override, words", [
    ({"E": 0.0}, "E=0"),
    ({"E": -1e6}, "E=-1e+06"),
    ({"poisson": 0.5}, "poisson=0.5"),
    ({"structure_x": 6.0}, "outside the flume"),
    ({"structure_x": 0.1}, "paddle"),
    ({"structure_x": 3.2}, "slope"),
])
def test_reef_fsi_bad_input(override, words):
    with pytest.raises(ConfigError, match=re.escape(words)):
        jaxmps.make_case("reef_fsi", dx=0.04, **override)


def test_cli_exits_2_on_bad_structure(tmp_path, capsys):
    from jaxmps.cli import main

    code = main(["run", "reef_fsi", "--dx", "0.04", "--set", "poisson=0.5", "--quiet",
                 "--out", str(tmp_path / "x.h5")])
    assert code == 2
    assert "poisson" in capsys.readouterr().err


def test_thin_structure_rejected():
    with pytest.raises(ConfigError, match="across"):
        jaxmps.make_case("cantilever", thickness=0.05, solid_dx=0.04)


def test_stiffer_E_than_the_substeps_allow_sets_status():
    """E is traced, the sub-step count static: raising E past the count's stability limit is
    caught inside the compiled step, named, and stops the run (never silently wrong)."""
    from jaxmps.core.state import Status, describe_status

    case = jaxmps.make_case("cantilever", solid_dx=0.01, E=1e7)
    ok = driver.rollout(case, case.params, 2, chunk=2)
    bad = driver.rollout(case, case.params.replace(E=1e8), 2, chunk=2)
    assert int(ok["status"][-1]) == 0
    assert int(bad["status"][-1]) & Status.SOLID_TIMESTEP
    assert "sub-step" in describe_status(int(bad["status"][-1]))[0][0]


def test_ensemble_over_E_equals_separate_runs():
    from jaxmps.run.ensemble import ensemble, grid

    case = jaxmps.make_case("cantilever", solid_dx=0.01, E=1e7)
    batch, coords = grid(case.params, E=[1e7, 1.5e7])
    tr = ensemble(case, batch, 20, chunk=10)
    for k, E in enumerate(coords["E"]):
        one = driver.rollout(case, case.params.replace(E=E), 20, chunk=10)
        np.testing.assert_allclose(np.asarray(tr["tip_displacement"][k]),
                                   np.asarray(one["tip_displacement"]), rtol=1e-10, atol=1e-15)
    # a stiffer beam sags less
    assert float(tr["tip_displacement"][1, -1, 1]) > float(tr["tip_displacement"][0, -1, 1])


def test_elastic_gate_geometry():
    """Antoci et al. (2007): the gate's fluid image stands at the column's right face, from the
    floor up, clamped above its 0.079 m free length; the rigid wall continues above it."""
    case = jaxmps.make_case("elastic_gate")
    sm, sd = case.cfg.solid, case.state.solid
    x, kind = np.asarray(case.state.position), np.asarray(case.state.kind)
    img = x[sm.start:sm.stop]
    assert np.all(kind[sm.start:sm.stop] == Kind.STRUCTURE)
    face = case.settings["gate_face"]
    assert math.isclose(face, 0.1 + 0.5 * 0.0025)
    assert img[:, 0].min() > face and img[:, 0].max() < face + 0.005
    ref, fixed = np.asarray(sd.ref), np.asarray(sd.fixed)
    free = ref[~fixed]
    assert math.isclose(free[:, 1].max() - free[:, 1].min() + 0.001, 0.079, rel_tol=0.02)
    assert ref[fixed, 1].min() > free[:, 1].max()  # clamped at the top
    assert case.dt == 5e-5 and case.cfg.out_of_domain == "remove"
