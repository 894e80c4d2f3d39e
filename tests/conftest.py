"""Shared fixtures. Numerical checks run in float64; runs are shared per session so that every
configuration compiles once (see the brief: keep the number of distinct configurations small)."""
import jax

jax.config.update("jax_enable_x64", True)

import pytest  # noqa: E402

import jaxmps  # noqa: E402


@pytest.fixture(scope="session")
def dam_case():
    return jaxmps.make_case("dam_break", dx=0.02)


@pytest.fixture(scope="session")
def dam_run(dam_case):
    """The study's dam break at dx = 0.02 for 0.5 s (surge reaches the far wall at ~0.3 s)."""
    return jaxmps.simulate(dam_case, t_end=0.5, every=50)


@pytest.fixture(scope="session")
def hydro_case():
    return jaxmps.make_case("hydrostatic", dx=0.02)


@pytest.fixture(scope="session")
def hydro_run(hydro_case):
    return jaxmps.simulate(hydro_case, t_end=2.0, every=500)
