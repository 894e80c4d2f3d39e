"""The ``table`` paddle law: a clamped cubic spline through a measured displacement record."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmps import data
from jaxmps.core.validation import ConfigError
from jaxmps.motion.table import Table, load_table, spline_table


def _record(n=41, T=2.0):
    t = np.linspace(0.0, T, n)
    return t, 0.1 * (1.0 - np.cos(np.pi * t / T)) + 0.002 * np.sin(7.0 * t)


def test_the_spline_interpolates_the_record_and_its_velocity_is_its_derivative():
    """Position equals every sample; velocity equals the central difference of position (the
    spline is C2, so the O(h^2) difference agrees to ~h^2 max|x'''|); at rest outside the record
    at its end values; zero velocity at both ends (clamped)."""
    t, x = _record()
    law = spline_table(t, x)
    pos = jax.vmap(lambda s: law.position(s, None))
    vel = jax.vmap(lambda s: law.velocity(s, None))
    np.testing.assert_allclose(np.asarray(pos(jnp.asarray(t))), x, atol=1e-14)
    s = jnp.linspace(0.01, 1.99, 397)
    h = 1e-5
    fd = (np.asarray(pos(s + h)) - np.asarray(pos(s - h))) / (2 * h)
    np.testing.assert_allclose(np.asarray(vel(s)), fd, atol=1e-7)
    assert float(law.velocity(jnp.asarray(0.0), None)) == pytest.approx(0.0, abs=1e-14)
    assert float(law.velocity(jnp.asarray(2.0), None)) == pytest.approx(0.0, abs=1e-14)
    assert float(law.position(jnp.asarray(-1.0), None)) == pytest.approx(x[0], abs=1e-14)
    assert float(law.position(jnp.asarray(5.0), None)) == pytest.approx(x[-1], abs=1e-14)
    assert float(law.velocity(jnp.asarray(5.0), None)) == 0.0
    # acceleration continuous across a knot (C2): one-sided second differences agree
    acc = jax.vmap(jax.grad(lambda s: law.velocity(s, None)))
    k = t[20]
    a = np.asarray(acc(jnp.asarray([k - 1e-9, k + 1e-9])))
    assert abs(a[0] - a[1]) < 1e-6 * max(1.0, abs(a[0]))
    assert law.stroke == pytest.approx(np.max(np.abs(x - x[0])), rel=1e-12)


def test_equal_records_make_equal_hashable_laws():
    """The law is a static argument: equal records are equal laws (one compilation), others not."""
    t, x = _record()
    a, b, c = spline_table(t, x), spline_table(t, x.copy()), spline_table(t, 1.01 * x)
    assert a == b and hash(a) == hash(b) and a != c
    assert isinstance(a, Table)


def test_the_bundled_composite_beach_record_loads_in_metres_on_its_own_clock():
    """Case C of Briggs et al. (1995): -20.30 cm at 258 s to 18.96 cm, a 39.26 cm stroke."""
    law = load_table(data.path("runup/briggs1995_composite_beach_paddle_trajectory"), "paddle_C_cm",
                     258.0, "cm")
    assert law.times[0] == pytest.approx(0.0)
    assert law.stroke == pytest.approx(0.3926, abs=1e-9)
    assert 0.5 < law.peak_speed() < 1.0


def test_bad_records_are_refused_with_the_cause(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("# a record\nt,x\n0,0\n1,0.1\n1,0.2\n2,0.3\n")
    with pytest.raises(ConfigError, match="must increase"):
        load_table(str(f))
    with pytest.raises(ConfigError, match="no displacement column 'y'"):
        load_table(str(f), "y")
    with pytest.raises(ConfigError, match="paddle_units"):
        load_table(str(f), units="inch")
    with pytest.raises(ConfigError, match="cannot be read"):
        load_table(str(tmp_path / "missing.csv"))
    with pytest.raises(ConfigError, match="at least 4"):
        spline_table([0.0, 1.0], [0.0, 1.0])
