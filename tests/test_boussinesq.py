"""The ideal-fluid flume reference (Peregrine's Boussinesq equations on a paddle-following grid)
against first-order solitary-wave theory: the Goring paddle must make the theory's wave, on time,
with the water's volume kept, before it can tell the MPS flume's errors from the paddle's."""
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmps import boussinesq, flume
from jaxmps.wavemaker import goring_solve, solitary_constants

G, h, H, L = 9.81, 0.2, 0.05, 4.0


@pytest.fixture(scope="module")
def goring_wave():
    """The analytic Goring record (X(t) - X(0), as the MPS PistonMotion) for H = 0.05 m."""
    k, c, _, _ = solitary_constants(H, h, G)
    t = np.arange(0.0, flume.crest_time(2.5, H, h) + 3.0 / (k * c), 1e-3)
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
        a = flume.crest(r["t"], eta, tau=tau)
        assert a["height"] == pytest.approx(H, rel=0.03)
        assert abs(a["time_mf"] - flume.crest_time(x, H, h)) < 0.010
        arrivals.append(a["time_mf"])
    assert (gauges[1] - gauges[0]) / (arrivals[1] - arrivals[0]) == pytest.approx(c, rel=0.01)


def test_reference_refuses_a_record_that_does_not_start_from_rest():
    t = np.arange(0.0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="start from rest"):
        boussinesq.flume(t, 0.01 + 0.1 * t, h, L, (1.0,), t_end=0.1, dx=0.05)
