"""Shared fixtures. Numerical checks run in float64; runs are shared per session so that every
configuration compiles once (see the brief: keep the number of distinct configurations small).

The suite runs on two workers (``pytest -n auto --dist loadgroup``, pytest-xdist): compilation is
single-threaded, so a 2-core machine runs two tests' compilations side by side. Each module is one
group (its module fixtures are built once), the modules that share the session runs below are one
group, and each notebook is its own group. XLA executables go to a persistent compilation cache
that the workers, the notebook kernels and the subprocess tests share, so a configuration compiled
by one is loaded by the others (set ``JAX_COMPILATION_CACHE_DIR`` to choose the folder)."""
import os
import tempfile

# before jax is imported, so that this process, its workers and their subprocesses all read it
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR",
                      os.path.join(tempfile.gettempdir(), "jaxmps-pytest-xla-cache"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import pytest  # noqa: E402

import jaxmps  # noqa: E402

#: modules that use the session runs below: one xdist group, so the runs are made once
SHARED_RUNS = {"test_physics", "test_ppe", "test_pressure_models", "test_shifting"}


def pytest_collection_modifyitems(items):
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1]
        if module == "test_notebooks" and "[" in item.nodeid:
            group = item.nodeid  # one notebook per group: six kernels spread over the workers
        elif module in SHARED_RUNS:
            group = "shared_runs"
        else:
            group = module
        item.add_marker(pytest.mark.xdist_group(group))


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
