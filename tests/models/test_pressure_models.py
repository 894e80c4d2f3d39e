"""Pressure-model strategies: IP1 reduces to BP, IP2's diagonal scaling, the surface tests."""
import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import jaxmps
from jaxmps import solver
from jaxmps.core.config import Density
from jaxmps.models.pressure import MODELS, StepContext, ip1_rescale
from jaxmps.numerics import operators as ops
from jaxmps.numerics import ppe


def _context(case, jitter=0.0):
    """A StepContext at the case's initial state, positions jittered for a nontrivial source."""
    s, cfg, prm = case.state, case.cfg, case.params
    x = s.position
    if jitter:
        rng = np.random.default_rng(0)
        fluid = np.asarray(s.kind) == 0
        x = x + jnp.asarray(np.where(fluid[:, None], rng.normal(0, jitter * cfg.l0, x.shape), 0))
    sc = solver.phases.start(s)
    fluid, member = sc.fluid, sc.member
    pairs = ops.make_pairs(x, s.nbr, s.active)
    w_pnd = ops.weight(pairs, cfg.re_pnd * cfg.l0, s.active)
    w_grad = ops.weight(pairs, cfg.re_grad * cfg.l0, member)
    w_lap = ops.weight(pairs, cfg.re_lap * cfg.l0, member)
    n_star = ops.number_density(w_pnd, s.capacity)
    u = jnp.asarray(np.random.default_rng(1).normal(0, 0.1, x.shape))
    pnd_prev = s.pnd * 0.999
    return StepContext(cfg, prm, s.pnd, pnd_prev, pairs, w_pnd, w_grad, w_lap, n_star, u, member)


def test_models_are_registered_and_hashable():
    assert set(MODELS) == {"qmps", "bp", "ip1", "ip2"}
    assert len({hash(m) for m in MODELS.values()}) == 4


def test_qmps_is_the_default_and_the_study_preset_gives_the_study_back():
    """Every case defaults to qmps with its stabilisers compiled in; ``preset="study"`` builds the
    same configuration and parameters as naming BP on a case with the old defaults, and a study
    model named with it keeps the study's settings (the fingerprint records those runs)."""
    case = jaxmps.make_case("dam_break", dx=0.04)
    assert case.cfg.model.name == "qmps" and case.cfg.velocity_filter and case.cfg.grad_correction
    assert case.cfg.div_correction and case.cfg.density == Density.WENDLAND
    prm = {k: float(getattr(case.params, k)) for k in jaxmps.models.QMPS.defaults}
    assert prm == jaxmps.models.QMPS.defaults
    assert prm["velocity_filter"] > 0 and prm["p_hat_weight"] == 0.5
    bp = jaxmps.make_case("dam_break", dx=0.04, model="bp")
    study = jaxmps.make_case("dam_break", dx=0.04, preset="study")
    assert study.cfg == bp.cfg
    assert study.params.to_dict() == bp.params.to_dict()
    assert not bp.cfg.shifting and not bp.cfg.grad_correction and not bp.cfg.velocity_filter
    assert not bp.cfg.div_correction and bp.cfg.density == Density.PND
    ip2 = jaxmps.make_case("plane_beach", dx=0.04, preset="study", model="ip2")
    assert ip2.cfg.model.name == "ip2" and ip2.cfg.re_grad == 2.1 and not ip2.cfg.grad_correction
    assert not ip2.cfg.div_correction and ip2.cfg.density == Density.PND
    # a qmps coefficient can still be set back by name
    off = jaxmps.make_case("dam_break", dx=0.04, velocity_filter=0.0, grad_correction=0.0)
    assert off.cfg.model.name == "qmps" and not off.cfg.velocity_filter and not off.cfg.grad_correction


def test_divergence_source_options_are_refused_where_they_would_do_nothing():
    """The corrected divergence and the Wendland density act on a divergence-based source: on BP
    or IP1 they are a ConfigError naming the models that have one, and a div_correction leaf on a
    case built without the phase is refused before it runs."""
    for keys in ({"density": "wendland"}, {"div_correction": 1.0}):
        with pytest.raises(jaxmps.ConfigError, match="ip2 or qmps"):
            jaxmps.make_case("hydrostatic", dx=0.04, model="ip1", **keys)
    ip2 = jaxmps.make_case("hydrostatic", dx=0.04, model="ip2", density="wendland")
    assert ip2.cfg.density == Density.WENDLAND and not ip2.cfg.div_correction
    with pytest.raises(jaxmps.ConfigError, match="div_correction=1"):
        jaxmps.simulate(ip2, t_end=0.001, params=ip2.params.replace(div_correction=1.0))


def test_ip1_with_unit_coefficients_is_bp(hydro_case):
    ctx = _context(hydro_case, jitter=0.05)
    ones = ctx.prm.replace(a0=1.0, a1=1.0, a2=1.0, relax=1.0)
    c1 = dataclasses.replace(ctx, prm=ones)
    b_bp = MODELS["bp"].source(c1)
    b_ip1 = MODELS["ip1"].source(c1)
    np.testing.assert_allclose(np.asarray(b_ip1), np.asarray(b_bp), rtol=1e-9,
                               atol=1e-9 * float(jnp.abs(b_bp).max()))
    assert float(jnp.abs(b_bp).max()) > 0  # a nontrivial source
    # the paper's coefficients weight the terms differently
    b_paper = MODELS["ip1"].source(ctx)
    assert not np.allclose(np.asarray(b_paper), np.asarray(b_bp))


def test_ip1_artificial_pressure_is_zero_on_a_uniform_interior(hydro_case):
    """The pair term (P_a,i + P_a,j) cancels on a full symmetric neighbourhood (no force at rest)
    and pushes edge particles inward-out only where the neighbourhood is incomplete."""
    ctx = _context(hydro_case)
    g = MODELS["ip1"].pressure_gradient(ctx, jnp.zeros(ctx.pnd.shape))
    fluid = np.asarray(hydro_case.state.kind) == 0
    z = np.asarray(hydro_case.state.position)[:, 1]
    # full neighbourhood, and no neighbour near the free surface (where P_a switches off)
    deep = z < z[fluid].max() - 3 * hydro_case.cfg.l0
    interior = fluid & deep & (np.asarray(ctx.n_star) > 0.999 * hydro_case.cfg.n0_pnd)
    assert interior.sum() > 100
    assert np.abs(np.asarray(g)[interior]).max() < 1e-8
    assert np.abs(np.asarray(g)[fluid]).max() > 1.0  # at the free surface it acts


def test_ip2_diagonal_scaling_on_assembled_matrix(hydro_case):
    ctx = _context(hydro_case)
    cfg, prm = hydro_case.cfg, hydro_case.params
    inner = ctx.member & ~MODELS["ip2"].surface(ctx)
    a_lap = 2 * cfg.dim / (cfg.lam * cfg.n0_lap)
    args = (ctx.pairs.idx, ctx.w_lap, inner, ctx.member, jnp.zeros(inner.shape), prm.rho, 0.0,
            prm.dt, a_lap)
    a1 = ppe.dense_matrix(ppe.assemble_system(*args, diag_scale=1.0))
    ac = ppe.dense_matrix(ppe.assemble_system(*args, diag_scale=1.001))
    inn = np.asarray(inner)[:cfg.rows]  # the system's rows (the trailing dummies have none)
    np.testing.assert_allclose(np.diag(ac)[inn], 1.001 * np.diag(a1)[inn], rtol=1e-14)
    np.testing.assert_array_equal(np.diag(ac)[~inn], 1.0)  # Dirichlet rows untouched
    off = ~np.eye(len(inn), dtype=bool)
    np.testing.assert_array_equal(ac[off], a1[off])
    assert np.linalg.eigvalsh(ac).min() > 0


@pytest.mark.parametrize("model", ["bp", "ip1", "ip2"])
def test_surface_flags_on_a_lattice_with_a_free_edge(hydro_case, model):
    """Hydrostatic start: the top row of the water (the free edge) is surface, the interior
    rows are not (BP: n < 0.97 n0; IP1: n < 0.8 n0; IP2: N < 0.8 N0)."""
    case = jaxmps.make_case("hydrostatic", dx=0.02, model=model)
    ctx = _context(case)
    free = np.asarray(case.model.surface(ctx))
    x = np.asarray(case.state.position)
    fluid = np.asarray(case.state.kind) == 0
    top = x[fluid, 1].max()
    assert np.all(free[fluid & np.isclose(x[:, 1], top)])
    deep = fluid & (x[:, 1] < top - 2.5 * case.cfg.l0) & (x[:, 0] > 3 * case.cfg.l0) & (
        x[:, 0] < x[fluid, 0].max() - 3 * case.cfg.l0)
    assert deep.sum() > 100 and not np.any(free[deep])


@pytest.mark.parametrize("model", ["ip1", "ip2", "qmps"])
def test_improved_models_are_quieter_at_rest_than_bp(model):
    """Short hydrostatic runs (0.6 s, dx = 0.04): the bottom-pressure fluctuation after 0.3 s is
    smaller with IP1/IP2 than with BP (the study's claim, at rest)."""
    out = {}
    for m in ("bp", model):
        case = jaxmps.make_case("hydrostatic", dx=0.04, model=m)
        t, p = jaxmps.simulate(case, t_end=0.6, every=300).probes["bottom_pressure"]
        out[m] = p[t > 0.3].std()
    assert out[model] < 0.5 * out["bp"], out


def test_ip2_source_splits_into_divergence_and_pnd_terms(hydro_case):
    """b = -w div u*/dt + gamma (n^k - n0)/(n0 dt^2): linear in the DF weight and in gamma."""
    ctx = _context(hydro_case, jitter=0.05)
    ip2 = MODELS["ip2"]
    src = lambda **kw: np.asarray(ip2.source(dataclasses.replace(ctx, prm=ctx.prm.replace(**kw))))
    pnd_only = src(df_weight=0.0, gamma=0.01)
    div_only = src(df_weight=1.0, gamma=0.0)
    n0, dt = ctx.cfg.n0_pnd, float(ctx.prm.dt)
    np.testing.assert_allclose(pnd_only, 0.01 * (np.asarray(ctx.pnd) - n0) / (n0 * dt**2))
    np.testing.assert_allclose(src(df_weight=0.99, gamma=0.01), 0.99 * div_only + pnd_only,
                               rtol=1e-12, atol=1e-9 * np.abs(div_only).max())
    assert np.abs(div_only).max() > 0


@pytest.mark.parametrize("model", ["bp", "ip1"])
def test_gradient_forms_on_a_linear_pressure(hydro_case, model):
    """A linear field p = p0 + a x + b z on the lattice: the plain gradient (``p_hat_weight``
    theta = 0, p_j - p_i) is exact on full interior neighbourhoods; Koshizuka's (theta = 1,
    p_j - p_hat_i) adds the one-body term (p_i - p_hat_i) sum_j r_ij w/r^2, zero on a symmetric
    neighbourhood too but not where it is incomplete (next to the free surface and the walls);
    theta in between is linear in theta (a traced leaf: one compilation for all values)."""
    ctx = _context(hydro_case)
    x = np.asarray(hydro_case.state.position)
    a, b = 300.0, -9810.0  # Pa/m
    p = jnp.asarray(20000.0 + a * x[:, 0] + b * x[:, 1])
    fluid = np.asarray(hydro_case.state.kind) == 0
    interior = fluid & (np.asarray(ctx.n_star) > 0.999 * hydro_case.cfg.n0_pnd)
    interior &= x[:, 1] < x[fluid, 1].max() - 3 * hydro_case.cfg.l0
    # IP1's artificial pressure pair term is zero at rest on full neighbourhoods (above)
    g = {th: np.asarray(MODELS[model].pressure_gradient(
        dataclasses.replace(ctx, prm=ctx.prm.replace(p_hat_weight=th)), p)) for th in (0.0, 0.5, 1.0)}
    np.testing.assert_allclose(g[0.0][interior], np.broadcast_to([a, b], (interior.sum(), 2)),
                               rtol=1e-9, atol=1e-6 * abs(b))
    np.testing.assert_allclose(g[1.0][interior], g[0.0][interior], rtol=0, atol=1e-6 * abs(b))
    assert np.abs(g[1.0] - g[0.0])[fluid].max() > 0.1 * abs(b)
    np.testing.assert_allclose(g[0.5], 0.5 * (g[0.0] + g[1.0]), rtol=1e-9, atol=1e-9 * abs(b))
    # theta = 1 is Koshizuka's form exactly
    p_hat = ops.neighbour_min(ctx.w_grad, ctx.pairs.idx, p)
    ref = ops.gradient(ctx.pairs, ctx.w_grad, p, hydro_case.cfg.n0_grad, phi_i=p_hat)
    if model == "bp":
        np.testing.assert_array_equal(g[1.0], np.asarray(ref))


def test_centroid_check_keeps_the_free_edge_and_clears_balanced_particles():
    """``surface_spread``: with every fluid particle of the hydrostatic lattice flagged, the
    neighbour-centroid check keeps the top row (offset 0.491 l0 at re = 2.1 l0) and clears the
    interior, including the particles beside the walls (walls and dummies balance them); the
    threshold acts on exactly that offset; 0 leaves the flags as they are."""
    from jaxmps.models.pressure import centroid_check

    case = jaxmps.make_case("hydrostatic", dx=0.02, model="ip2")
    ctx = _context(case)
    fluid = np.asarray(case.state.kind) == 0
    x = np.asarray(case.state.position)
    top = np.isclose(x[:, 1], x[fluid, 1].max()) & fluid
    flagged = jnp.asarray(fluid)

    def check(spread):
        return np.asarray(centroid_check(dataclasses.replace(
            ctx, prm=ctx.prm.replace(surface_spread=spread)), flagged))

    np.testing.assert_array_equal(check(0.0), fluid)
    kept = check(0.2)
    assert np.all(kept[top])
    below = fluid & (x[:, 1] < x[fluid, 1].max() - 2.5 * case.cfg.l0)
    assert below.sum() > 300 and not np.any(kept[below])
    # the top row's offset is 0.491 l0 (corners excluded: their neighbourhood is cut twice)
    edge = top & (x[:, 0] > 3 * case.cfg.l0) & (x[:, 0] < x[fluid, 0].max() - 3 * case.cfg.l0)
    assert np.all(check(0.48)[edge]) and not np.any(check(0.50)[edge])


def test_cone_scan_clears_the_row_below_the_surface():
    """``surface_scan``: a centroid threshold below the second row's offset (0.015 l0 on the
    lattice: only the neighbour at 2 l0 straight up is missing) keeps the two top rows; the cone
    scan clears the second, whose neighbour at l0 sits on its normal, once the scan radius passes
    l0, and keeps the whole top row, whose nearest neighbours lie at 90 degrees to the normal."""
    from jaxmps.models.pressure import centroid_check

    case = jaxmps.make_case("hydrostatic", dx=0.02, model="ip2")
    ctx = _context(case)
    fluid = np.asarray(case.state.kind) == 0
    x = np.asarray(case.state.position)
    row = np.round((x[fluid, 1].max() - x[:, 1]) / case.cfg.l0).astype(int)
    flagged = jnp.asarray(fluid)

    def rows(scan):
        prm = ctx.prm.replace(surface_spread=1e-3, surface_scan=scan)
        kept = np.asarray(centroid_check(dataclasses.replace(ctx, prm=prm), flagged))
        assert not np.any(kept & ~fluid)
        return {int(r): int(n) for r, n in zip(*np.unique(row[kept], return_counts=True))}

    top = int(np.sum(fluid & (row == 0)))
    assert rows(0.0) == {0: top, 1: top}
    assert rows(0.9) == {0: top, 1: top}
    assert rows(1.1) == {0: top}
    assert rows(2.1) == {0: top}


def test_cone_scan_needs_the_centroid_check_and_fits_the_pnd_radius():
    from jaxmps.core.validation import ConfigError

    with pytest.raises(ConfigError, match="surface_spread > 0"):
        jaxmps.make_case("hydrostatic", dx=0.02, surface_spread=0.0, surface_scan=2.1)
    with pytest.raises(ConfigError, match="re_pnd=2.1"):
        jaxmps.make_case("hydrostatic", dx=0.02, surface_spread=0.2, surface_scan=2.5)
    case = jaxmps.make_case("hydrostatic", dx=0.02, surface_spread=0.2, surface_scan=2.1)
    assert float(case.params.surface_scan) == 2.1


def test_grad_correction_on_a_case_built_without_it_is_a_config_error():
    """The corrected gradient is compiled in at build time: asking a case built without it for
    grad_correction > 0 (simulate, ensemble, calibrate) names the fix instead of ignoring it."""
    from jaxmps import calibration as cal
    from jaxmps.core.validation import ConfigError
    from jaxmps.run.ensemble import ensemble, grid

    case = jaxmps.make_case("hydrostatic", dx=0.04, model="ip2", tank_width=0.3, depth=0.3,
                            tank_height=0.4)
    assert not case.cfg.grad_correction
    with pytest.raises(ConfigError, match="grad_correction=1"):
        jaxmps.simulate(case, t_end=0.01, params=case.params.replace(grad_correction=1.0))
    batch, _ = grid(case.params, grad_correction=[0.0, 1.0])
    with pytest.raises(ConfigError, match="corrected gradient"):
        ensemble(case, batch, 2)
    ref = cal.Trace(np.array([0.001]), np.array([0.0]), "x")
    with pytest.raises(ConfigError, match="corrected gradient"):
        cal.calibrate(case, cal.TraceLoss("bottom_pressure", ref), ("grad_correction",), 2)
    assert jaxmps.make_case("hydrostatic", dx=0.04, grad_correction=1.0).cfg.grad_correction


def _relax(a0, a1, dt, t_end, e0=1.0, de0=0.0):
    """The linearised IP1 density error e(t) (e^{k+1} = (2 - a0 - a1) e^k - (1 - a1) e^{k-1})
    from e = e0 with slope de0 (1/s), sampled at t_end (s)."""
    e_prev, e = e0 - de0 * dt, e0
    for _ in range(int(round(t_end / dt))):
        e_prev, e = e, (2 - a0 - a1) * e - (1 - a1) * e_prev
    return e


@pytest.mark.parametrize("a0,a1", [(0.096, 0.96), (0.5, 0.5)])  # real roots; a complex pair
def test_ip1_rescale_keeps_the_density_error_decay_per_second(a0, a1):
    """The rescaled coefficients relax a density error by the same factor per second at the new
    step, mode by mode: the per-step reuse relaxes it at twice the rate at half the step."""
    z = np.roots([1, a0 + a1 - 2, 1 - a1])
    for dt in (5e-4, 2.5e-4, 2e-3):
        b0, b1 = ip1_rescale(a0, a1, dt, 1e-3)
        zb = np.roots([1, b0 + b1 - 2, 1 - b1])
        np.testing.assert_allclose(np.sort_complex(zb), np.sort_complex(z ** (dt / 1e-3)),
                                   rtol=1e-9, atol=1e-12)
    # the slow mode alone (started on it): the same e(t) over 20 ms at 1e-3 and 5e-4 s
    zs = np.max(np.abs(z))
    if np.all(np.isreal(z)):
        b0, b1 = ip1_rescale(a0, a1, 5e-4, 1e-3)
        ref = _relax(a0, a1, 1e-3, 0.02, de0=np.log(zs) / 1e-3)
        new = _relax(b0, b1, 5e-4, 0.02, de0=np.log(zs) / 1e-3)
        reused = _relax(a0, a1, 5e-4, 0.02, de0=np.log(zs) / 1e-3)
        assert abs(new - ref) < 0.02 * abs(ref) and abs(ref - zs ** 20) < 0.05 * zs ** 20
        assert reused < 0.5 * ref  # per-step reuse relaxes twice as fast per second
    assert ip1_rescale(a0, a1, 1e-3, 1e-3) == (a0, a1)
    assert ip1_rescale(*ip1_rescale(a0, a1, 5e-4, 1e-3), 1e-3, 5e-4) == pytest.approx((a0, a1))


def test_ip1_rescale_refuses_dead_beat_and_bad_steps():
    with pytest.raises(ValueError, match="dead-beat"):
        ip1_rescale(1.0, 1.0, 5e-4)  # BP's coefficients: the error is gone in one step
    with pytest.raises(ValueError, match="> 0"):
        ip1_rescale(0.096, 0.96, 0.0)


def test_short_hat_kernel_keeps_the_gradient_exact_and_tends_to_one_kernel(hydro_case):
    """``re_hat``: the neighbourhood-minimum term (p_hat and its one-body repulsion) on its own
    kernel. On a linear pressure it is still zero on full interior neighbourhoods (the gradient
    exact there), it differs from the one-kernel form where the neighbourhood is incomplete,
    and as re_hat -> re_grad it tends to the one-kernel form (the split is exact algebra)."""
    ctx = _context(hydro_case)
    cfg = hydro_case.cfg
    x = np.asarray(hydro_case.state.position)
    a, b = 300.0, -9810.0  # Pa/m
    p = jnp.asarray(20000.0 + a * x[:, 0] + b * x[:, 1])
    fluid = np.asarray(hydro_case.state.kind) == 0
    interior = fluid & (np.asarray(ctx.n_star) > 0.999 * cfg.n0_pnd)
    interior &= x[:, 1] < x[fluid, 1].max() - 3 * cfg.l0

    def grad(re_hat):
        c = dataclasses.replace(ctx, cfg=cfg.replace(re_hat=re_hat))
        return np.asarray(MODELS["ip1"].pressure_gradient(c, p))

    one, short = grad(0.0), grad(1.5)
    np.testing.assert_allclose(short[interior], np.broadcast_to([a, b], (interior.sum(), 2)),
                               rtol=1e-9, atol=1e-6 * abs(b))
    assert np.abs(short - one)[fluid].max() > 0.02 * abs(b)  # 5.6 % of the slope, at the edge
    near = grad(cfg.re_grad * (1 - 1e-9))
    np.testing.assert_allclose(near, one, rtol=0, atol=1e-5 * abs(b))


@pytest.mark.parametrize("re_hat", [0.9, 2.5])
def test_hat_kernel_outside_one_to_re_grad_is_a_config_error(re_hat):
    with pytest.raises(jaxmps.ConfigError, match="re_hat"):
        jaxmps.make_case("hydrostatic", dx=0.05, model="ip1", re_hat=re_hat)


def test_hand_built_config_with_a_bad_hat_kernel_is_refused_before_running():
    """make_case checks re_hat, but a StaticConfig edited by hand has not been through it: the
    host check every run / ensemble / calibration calls refuses it too."""
    from jaxmps.core.validation import check_compiled

    case = jaxmps.make_case("hydrostatic", dx=0.05, model="ip1")
    check_compiled(case.cfg, case.params)
    with pytest.raises(jaxmps.ConfigError, match=r"re_hat=2\.5 l0 must lie in \(1, re_grad = 2\.1\]"):
        check_compiled(case.cfg.replace(re_hat=2.5), case.params)
    with pytest.raises(jaxmps.ConfigError, match="re_lap=0.9 l0 must exceed 1"):
        check_compiled(case.cfg.replace(re_lap=0.9), case.params)
