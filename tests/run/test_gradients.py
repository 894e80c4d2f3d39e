"""Gradients through whole (checkpointed) rollouts: adjoint PPE gradients against central finite
differences in float64 for every calibrated coefficient, and one compilation of jit(grad)."""
import jax
import jax.numpy as jnp
import pytest

import jaxmps

#: a small tank at rest (dx = 0.04: 7 x 7 fluid particles): the start-up transient of the
#: bottom pressure is smooth, and every IP1/IP2 source term takes part in it.
SMALL_TANK = dict(dx=0.04, tank_width=0.3, depth=0.3, tank_height=0.4)


def _fd(f, x, rel=1e-5):
    """Central difference with a step of ``rel`` |x|. A rollout loss is only piecewise smooth
    (pressure clamped at 0, surface flags and neighbour lists switch at thresholds): steps of
    1e-3 |x| straddle such switches and disagree with the exact gradient by ~1e-3, steps of
    1e-5 |x| stay inside one smooth piece (truncation ~1e-10, rounding and CG ~1e-7)."""
    h = rel * abs(x)
    return (f(x + h) - f(x - h)) / (2 * h)


#: the IP2 and qmps tanks are built with the corrected pressure gradient half blended in (kappa =
#: 0.5): one compilation checks d/d(kappa) beside the model's own coefficients
BUILD = {"ip1": {}, "ip2": {"grad_correction": 0.5}, "qmps": {"grad_correction": 0.5}}


def _value_and_grad(loss):
    """One compiled value_and_grad serves the gradient and the finite differences (a separate
    jit(loss) would be a second compilation of the same rollout)."""
    vg = jax.jit(jax.value_and_grad(loss))
    return (lambda p: vg(p)[0]), (lambda p: vg(p)[1]), vg


@pytest.fixture(scope="module", params=["ip1", "ip2", "qmps"])
def tank(request):
    case = jaxmps.make_case("hydrostatic", model=request.param, cg_tol=1e-12,
                            **BUILD[request.param], **SMALL_TANK)

    def loss(prm):
        tr = jaxmps.rollout(case, prm, 40, chunk=10)
        return jnp.mean(tr["bottom_pressure"] ** 2) / 1e6

    return (case, *_value_and_grad(loss))


COEFFS = {"ip1": ("a0", "a1", "a2", "nu", "p_art"), "ip2": ("gamma", "c", "nu", "grad_correction"),
          "qmps": ("gamma", "c", "p_hat_weight", "velocity_filter", "grad_correction", "div_correction")}
#: FD step relative to the value: nu changes the loss by only ~3e-11 over a 1e-5 step (below
#: the CG noise of the loss), and the loss is linear in nu far beyond 1e-2 steps.
REL = {"nu": 1e-2}


def test_pressure_trace_gradients_match_finite_differences(tank):
    """d(mean squared bottom pressure over 40 steps)/d(coefficient), rel. 1e-5 (IP2: with the
    corrected gradient's blend kappa among them)."""
    case, loss, grad, _ = tank
    g = grad(case.params)
    for name in COEFFS[case.cfg.model.name]:
        v = float(getattr(case.params, name))
        fd = _fd(lambda x: float(loss(case.params.replace(**{name: x}))), v, REL.get(name, 1e-5))
        ad = float(getattr(g, name))
        assert abs(fd) > 1e-12, f"{name}: the loss does not depend on it"
        assert ad == pytest.approx(fd, rel=1e-5), name


def test_jit_grad_compiles_once(tank):
    case, _, grad, vg = tank
    grad(case.params)
    n = vg._cache_size()
    grad(case.params.replace(gamma=0.02, a0=0.1))  # other values: same compilation
    assert vg._cache_size() == n == 1


@pytest.mark.parametrize("coarse_solve", ["dense", "multigrid"])
def test_dam_break_gradient_before_impact(coarse_solve):
    """Small dam break (dx = 0.04), IP1, 40 steps: surge front and column height against the
    coefficients of the source and the viscosity; with either coarse solve of the preconditioner
    (multigrid forced on this small case: it only steers CG, the gradient is the adjoint's)."""
    case = jaxmps.make_case("dam_break", dx=0.04, model="ip1", cg_tol=1e-12,
                            coarse_solve=coarse_solve)

    def loss(prm):
        tr = jaxmps.rollout(case, prm, 40, chunk=10)
        return jnp.mean(tr["column_height"]) + jnp.mean(tr["front"])

    f, grad, _ = _value_and_grad(loss)
    g = grad(case.params)
    for name in ("a0", "a1", "nu"):
        v = float(getattr(case.params, name))
        fd = _fd(lambda x: float(f(case.params.replace(**{name: x}))), v, REL.get(name, 1e-5))
        assert float(getattr(g, name)) == pytest.approx(fd, rel=1e-5), name


def test_shifting_strength_gradient():
    """IP1 with particle shifting in the small tank, from its state after 0.2 s (the lattice has
    lost its regularity, so the shift acts): d(loss)/d(shift) and d(loss)/d(a0) against central
    differences (rel. 1e-5), the shift strength being a traced leaf like the others."""
    case = jaxmps.make_case("hydrostatic", model="ip1", cg_tol=1e-12, shift=0.1, **SMALL_TANK)
    s0 = jaxmps.simulate(case, t_end=0.2, every=10**6).state

    def loss(prm):
        tr = jaxmps.rollout(case, prm, 40, chunk=10, state=s0)
        return jnp.mean(tr["bottom_pressure"] ** 2) / 1e6

    f, grad, _ = _value_and_grad(loss)
    g = grad(case.params)
    for name in ("shift", "a0"):
        v = float(getattr(case.params, name))
        fd = _fd(lambda x: float(f(case.params.replace(**{name: x}))), v)
        assert abs(fd) > 1e-3, f"{name}: the loss does not depend on it"
        assert float(getattr(g, name)) == pytest.approx(fd, rel=1e-5), name
    # the neighbour-centroid check is a traced switch inside lax.cond: the same compiled
    # gradient runs its branch; d/d(a0) still matches, and no gradient flows through the check
    checked = case.params.replace(surface_spread=0.2)
    gc = grad(checked)
    fd = _fd(lambda x: float(f(checked.replace(a0=x))), float(checked.a0))
    assert float(gc.a0) == pytest.approx(fd, rel=1e-5)
    assert float(gc.surface_spread) == 0.0
