"""The ideal-fluid flume reference (Peregrine's Boussinesq equations on a paddle-following grid)
against first-order solitary-wave theory: the Goring paddle must make the theory's wave, on time,
with the water's volume kept, before it can tell the MPS flume's errors from the paddle's."""
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmps.analysis import boussinesq, waves
from jaxmps.motion.paddles import goring_solve, solitary_constants

G, h, H, L = 9.81, 0.2, 0.05, 4.0


@pytest.fixture(scope="module")
def goring_wave():
    """The analytic Goring record (X(t) - X(0), as the MPS PistonMotion) for H = 0.05 m."""
    k, c, _, _ = solitary_constants(H, h, G)
    t = np.arange(0.0, waves.crest_time(2.5, H, h) + 3.0 / (k * c), 1e-3)
    X = np.asarray(goring_solve(jnp.asarray(t), jnp.asarray(H), jnp.asarray(h), G)[0])
    X = X - X[0]
    gauges = (1.0, 2.0)
    return t, X, gauges, boussinesq.flume(t, X, h, L, gauges, t_end=float(t[-1]), dx=0.02)


def test_reference_keeps_the_volume(goring_wave):
    """Cells exchange water only through their faces, and the paddle and end wall are faces:
    the volume holds to round-off while the paddle pushes S h = 0.046 m^2 into the wave."""
    t, X, _, r = goring_wave
    assert np.max(np.abs(r["volume"])) < 1e-12 * h * L
    assert r["paddle"][-1] == pytest.approx(X[-1], rel=1e-9)


def test_goring_paddle_makes_the_theory_wave_in_an_ideal_fluid(goring_wave):
    """Crest within 3 % of H at 1 and 2 m (measured +1.8 / +1.7 %), matched-filter arrivals within
    10 ms of the theory's crest time (x + 3.8/k)/c (measured +2.8 / +6.4 ms), celerity between the
    gauges within 1 % of sqrt(g(h + H)) (measured -0.5 %): the paddle law and the estimators are
    right, so a larger error in an MPS flume is the scheme's."""
    _, _, gauges, r = goring_wave
    k, c, _, _ = solitary_constants(H, h, G)
    tau = 1.0 / (k * c)
    arrivals = []
    for x, eta in zip(gauges, r["eta"]):
        a = waves.crest(r["t"], eta, tau=tau)
        assert a["height"] == pytest.approx(H, rel=0.03)
        assert abs(a["time_mf"] - waves.crest_time(x, H, h)) < 0.010
        arrivals.append(a["time_mf"])
    assert (gauges[1] - gauges[0]) / (arrivals[1] - arrivals[0]) == pytest.approx(c, rel=0.01)


def test_reference_refuses_a_record_that_does_not_start_from_rest():
    t = np.arange(0.0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="start from rest"):
        boussinesq.flume(t, 0.01 + 0.1 * t, h, L, (1.0,), t_end=0.1, dx=0.05)


# ------------------------------------------------------------------------------------------------
# the fully nonlinear reference (Serre / Green-Naghdi): whose solitary wave a paddle makes

H_BIG, L_SERRE, GAUGES_SERRE = 0.07, 4.5, (1.0, 2.0, 3.0)


def _serre_run(theory):
    """The analytic record of Goring's law aimed at ``theory``'s wave, H = 0.07 m (H/h = 0.35),
    run through the Serre equations at dx 0.02 m until the crest has passed 3 m."""
    k, c, _, _ = solitary_constants(H_BIG, h, G, theory)
    t_end = waves.crest_time(GAUGES_SERRE[-1], H_BIG, h, theory=theory) + 3.0 / (k * c)
    t = np.arange(0.0, t_end, 1e-3)
    X = np.asarray(goring_solve(jnp.asarray(t), jnp.asarray(H_BIG), jnp.asarray(h), G,
                                theory=theory)[0])
    r = boussinesq.flume(t, X - X[0], h, L_SERRE, GAUGES_SERRE, t_end=t_end, dx=0.02,
                         equations="serre")
    arrivals = [waves.crest(r["t"], e, tau=1.0 / (k * c))["time_mf"] for e in r["eta"]]
    cel = np.polyfit(arrivals, GAUGES_SERRE, 1)[0]
    return r, np.max(r["eta"], axis=1) / H_BIG - 1.0, cel / c - 1.0


@pytest.fixture(scope="module")
def serre_runs():
    return {theory: _serre_run(theory) for theory in ("rayleigh", "boussinesq")}


def test_serre_reference_carries_rayleighs_wave_unchanged(serre_runs):
    """Rayleigh's solitary wave is the exact solitary wave of the Serre equations, and the
    rayleigh paddle moves with its depth-averaged velocity: the reference's crest stays within
    0.5 % of H at 1, 2 and 3 m and travels at sqrt(g(h + H)) within 0.3 % (measured at dx 0.01,
    8 m flume: within 0.07 % and 0.01 % from 1 to 5 m); the volume holds to round-off."""
    r, crest, cel = serre_runs["rayleigh"]
    assert np.max(np.abs(crest)) < 0.005, crest
    assert abs(cel) < 0.003, cel
    assert np.max(np.abs(r["volume"])) < 1e-12 * h * L_SERRE


def test_goring_paddle_loses_height_in_the_fully_nonlinear_reference(serre_runs):
    """Goring's paddle pushes the Boussinesq wave, 18 % narrower than Rayleigh's at H/h = 0.35:
    in the ideal fluid the pulse sheds that excess and its crest falls along the flume (measured
    at dx 0.01: -2.4, -4.9, -6.4 % at 1, 2, 3 m), and it travels slow (-1.6 %). So at this
    height a Goring wave is 5 % low at the study's gauge before any numerical loss."""
    _, crest, cel = serre_runs["boussinesq"]
    assert crest[0] > crest[1] > crest[2], crest
    assert -0.08 < crest[1] < -0.03, crest
    assert -0.03 < cel < -0.005, cel


def test_serre_and_peregrine_agree_for_a_small_wave():
    """At H/h = 0.05 both models are the same to their common order: the crests at 1 and 2 m of
    the same Goring record agree within 0.5 % of H."""
    Hs = 0.01
    k, c, _, _ = solitary_constants(Hs, h, G)
    t = np.arange(0.0, waves.crest_time(2.0, Hs, h) + 3.0 / (k * c), 1e-3)
    X = np.asarray(goring_solve(jnp.asarray(t), jnp.asarray(Hs), jnp.asarray(h), G)[0])
    crests = [np.max(boussinesq.flume(t, X - X[0], h, 3.0, (1.0, 2.0), t_end=float(t[-1]),
                                      dx=0.02, equations=eq)["eta"], axis=1)
              for eq in ("peregrine", "serre")]
    np.testing.assert_allclose(crests[1], crests[0], atol=0.005 * Hs)


def test_unknown_reference_equations_are_refused():
    t = np.arange(0.0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="unknown equations 'euler'"):
        boussinesq.flume(t, 0.0 * t, h, L, (1.0,), t_end=0.1, dx=0.05, equations="euler")
