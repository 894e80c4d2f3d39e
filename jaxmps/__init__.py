"""jaxmps: a differentiable Moving Particle Semi-implicit (MPS) simulator on JAX.

Public surface::

    case = jaxmps.make_case("dam_break", dx=0.02, model="bp")
    run = jaxmps.simulate(case, t_end=0.5, out="run.h5", progress=True)
    traces = jaxmps.rollout(case, case.params, n_steps=200)     # pure, differentiable
    run = jaxmps.io.load("run.h5")
    batch, coords = jaxmps.ensemble.grid(case.params, a0=[0.05, 0.1])
    traces = jaxmps.ensemble.ensemble(case, batch, n_steps=200)  # vmapped, sharded
    result = jaxmps.calibration.calibrate(case, loss, ("a0", "a1"), n_steps=200)
"""
from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("jaxmps")
except _metadata.PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0.0.0+unknown"

from jaxmps.core.runtime import limit_blas_threads  # noqa: E402

limit_blas_threads()  # before any compiled step runs

from jaxmps import calibration, data  # noqa: E402
from jaxmps.cases import CASES, Case, case_keys, make_case  # noqa: E402
from jaxmps.core.config import StaticConfig, lattice_reference  # noqa: E402
from jaxmps.core.params import Params, make_params  # noqa: E402
from jaxmps.core.state import Kind, ParticleState, Status, Surface  # noqa: E402
from jaxmps.core.validation import ConfigError  # noqa: E402
from jaxmps.models import MODELS, PressureModel  # noqa: E402
from jaxmps.run import ensemble, io  # noqa: E402
from jaxmps.run.driver import SimulationError, resume, rollout, simulate  # noqa: E402

__all__ = [
    "CASES", "Case", "ConfigError", "calibration", "data", "ensemble", "Kind", "MODELS", "Params", "ParticleState",
    "PressureModel",
    "SimulationError", "StaticConfig", "Status", "Surface", "case_keys", "io", "lattice_reference",
    "make_case", "make_params", "resume", "rollout", "simulate",
]
