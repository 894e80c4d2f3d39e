"""The semi-implicit MPS step (:mod:`.step`), its phases (:mod:`.phases`) and chunked scans of it
(:mod:`.scan`)."""
from jaxmps.solver.forward import solid_step, step
from jaxmps.solver.scan import diagnostics, make_chunk, scan_steps

__all__ = ["diagnostics", "make_chunk", "scan_steps", "solid_step", "step"]
