"""Static configuration: everything that fixes array shapes or the compiled program.

A :class:`StaticConfig` is hashable and passed to jitted functions as a static argument; a new
value means a new compilation, so it holds only what genuinely changes the program: capacities,
radii (they set the neighbour-table width), the pressure-model name, solver limits and the
lattice reference values n0 and lambda derived from the radii.
"""
from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np


class OutOfDomain(enum.StrEnum):
    """What a particle that leaves the domain does: ``STOP`` the run (a status bit) or
    ``REMOVE`` it (it becomes an inactive ghost, counted)."""

    STOP = "stop"
    REMOVE = "remove"


class Preconditioner(enum.StrEnum):
    """CG preconditioner of the pressure solve: ``JACOBI`` (diagonal), ``TWO_LEVEL``
    (Jacobi-smoothed multiplicative two-level) or ``ADDITIVE`` (Jacobi plus a coarse correction on
    aggregates)."""

    JACOBI = "jacobi"
    TWO_LEVEL = "two_level"
    ADDITIVE = "additive"


class Density(enum.StrEnum):
    """The density measure of the PND term of a divergence-based source (IP2's gamma term).

    ``PND``: the MPS number density n^k, sum_j (r_e / r - 1) within re_pnd (Tanaka & Masunaga
    2010). ``WENDLAND``: sum_j W(r / r_e) of the Wendland C2 kernel W(q) = (1 - q)^4 (1 + 4 q)
    over the same neighbours (within re_pnd), at the predicted positions r*. Under a change of the
    lattice's shape that keeps its area (a column narrowing as a wave crest rises through it:
    x / s, z s) the PND reads a compression that is not there, 1.45 / 7.5 % at s = 1.1 / 1.25,
    and the PND term dilates the fluid to undo it; the Wendland sum reads 0.02 / 1.8 %, while it
    reads a true 5 % dilation as -8.9 % (the PND: -6.8 %; docs/results/quiet_model.md)."""

    PND = "pnd"
    WENDLAND = "wendland"


class Lattice(enum.StrEnum):
    """Initial particle lattice, from which the reference values n0 and lambda come."""

    SQUARE = "square"
    HEX = "hex"


#: hexagonal (triangular) lattice of the same number density as the square one of spacing l0:
#: neighbour spacing a = sqrt(2 / sqrt 3) l0 ~ 1.0746 l0, rows sqrt(3)/2 a ~ 0.9306 l0 apart
HEX_SPACING = math.sqrt(2.0 / math.sqrt(3.0))
HEX_ROW = 0.5 * math.sqrt(3.0) * HEX_SPACING
LATTICES = tuple(lat.value for lat in Lattice)


def lattice_offsets(re_over_l0: float, dim: int = 2, lattice: str = "square") -> np.ndarray:
    """(n, dim) offsets, in units of l0, of the lattice nodes within ``re_over_l0`` of a node
    (the node itself excluded). ``lattice``: ``square`` (spacing 1) or ``hex`` (2D only: spacing
    :data:`HEX_SPACING`, rows :data:`HEX_ROW` apart, odd rows shifted by half a spacing; one
    particle per l0^2 as on the square lattice)."""
    if lattice == "hex":
        if dim != 2:
            raise ValueError("the hex lattice is two-dimensional")
        m = int(math.ceil(re_over_l0 / HEX_ROW)) + 2
        i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
        x = (i + 0.5 * (j % 2)) * HEX_SPACING
        p = np.stack([x.ravel(), (j * HEX_ROW).ravel()], axis=1)
    elif lattice == "square":
        m = max(4, int(math.ceil(re_over_l0)) + 1)
        ax = np.arange(-m, m + 1, dtype=np.float64)
        p = np.stack([g.ravel() for g in np.meshgrid(*([ax] * dim), indexing="ij")], axis=1)
    else:
        raise ValueError(f"unknown lattice {lattice!r}; valid: {', '.join(LATTICES)}")
    r = np.sqrt(np.sum(p**2, axis=1))
    return p[(r > 1e-12) & (r < re_over_l0)]


def wendland(q):
    """The Wendland C2 kernel (1 - q)^4 (1 + 4 q) of q = r / r_e in [0, 1] (unnormalised: only
    ratios to its lattice sum are used); NumPy or JAX arrays."""
    return (1.0 - q) ** 4 * (1.0 + 4.0 * q)


def lattice_reference(re_over_l0: float, dim: int = 2, lattice: str = "square") -> dict[str, float]:
    """Reference PND n0, Laplacian lambda/l0^2 and neighbour count N0 on the initial lattice.

    Particle i sits at a node of the lattice (:func:`lattice_offsets`; the square one as in
    MPS-Basic ``refvalues.cpp``, docs/method.md).

    Returns:
      dict with ``n0`` = sum_j w(r_j), ``lam`` = sum_j r_j^2 w_j / sum_j w_j (in units of l0^2)
      and ``N0`` = number of j with 0 < r_j < r_e.
    """
    r = np.sqrt(np.sum(lattice_offsets(re_over_l0, dim, lattice) ** 2, axis=1))
    w = re_over_l0 / r - 1.0
    return {"n0": float(w.sum()), "lam": float((r**2 * w).sum() / w.sum()), "N0": float(r.size),
            "n0_wendland": float(wendland(r / re_over_l0).sum())}


@dataclasses.dataclass(frozen=True)
class StaticConfig:
    """Shapes and program structure of one compiled simulation.

    Attributes:
      l0: initial particle spacing, m.
      re_pnd, re_grad, re_lap: radii of the PND, gradient (and divergence) and Laplacian
        operators, in units of l0 (defaults 2.1 / 2.1 / 3.1, the Koshizuka-lab sample code).
      re_hat: radius in l0 of the pressure gradient's neighbourhood-minimum term (p_hat and its
        one-body repulsion, :meth:`jaxmps.pressure_models.PressureModel.pressure_gradient`),
        in (1, re_grad]; 0 (default) = re_grad, the one kernel of Koshizuka et al. (1998).
      skin: extra neighbour-list radius, in units of l0: the table stays valid while no two
        nearby particles have moved by more than skin relative to each other since it was built
        (:func:`jaxmps.neighbors.needs_rebuild`).
      capacity: number of particle slots N.
      table_rows: number R of leading slots that have a row in the neighbour table (None: all
        N). The slots from R on must be dummies: they only complete the number density of
        their neighbours, so they cost no row in any (R, K) pass, CG matvec or table build.
        The case builders store the fixed dummies last (:func:`jaxmps.cases.make_case` sets R).
      max_neighbors: neighbour table width K.
      cell_capacity: particles M in a row of three cells of the cell list.
      domain_lo, domain_hi: corners of the neighbour-search domain, m; leaving it is an error.
      model: the pressure model, a :class:`jaxmps.models.PressureModel` strategy object (BP, IP1,
        IP2): the step reads it from here and nowhere else.
      clamp_negative: set negative solved pressures to 0 (BP does; docs/method.md).
      collision: apply the collision model (§2.7).
      shifting: apply particle shifting after the corrector (:mod:`jaxmps.shifting`, strength
        ``Params.shift``); the case builder sets it when ``shift > 0``.
      velocity_filter: apply the consistent velocity filter after the corrector
        (:mod:`jaxmps.numerics.filtering`, strength ``Params.velocity_filter``); the case builder
        sets it when ``velocity_filter > 0``.
      dim: 2 (x, z) or 3 (x, y, z; z up): the dimension of every position, of the lattice
        reference values and of the cell grid; the case builder sets it from its positions.
      lattice: the initial particle lattice the reference values n0, lambda and N0 come from
        (``square``, or ``hex`` in 2D, :func:`lattice_offsets`); the case builder sets it.
      grad_correction: compile the corrective-matrix pressure gradient in (blend
        ``Params.grad_correction``); the case builder sets it when ``grad_correction > 0``.
      div_correction: compile the corrective-matrix divergence of a divergence-based source in
        (blend ``Params.div_correction``); the case builder sets it when ``div_correction > 0``.
      density: the density measure of the PND term of a divergence-based source
        (:class:`Density`); ``WENDLAND`` adds a kernel sum per step on the near table.
      cg_tol: relative residual |b - Ax| / |b| at which CG stops.
      cg_maxiter: iteration limit; stopping above ``cg_tol`` sets a status bit.
      courant_max: Courant number max|u| dt / l0 above which the run stops.
      out_of_domain: ``"stop"``: a particle leaving the domain is an error; ``"remove"``: it
        becomes a ghost (inactive) and is counted in the ``n_active`` diagnostic, as open MPS
        codes do with splash thrown out of an open tank.
      preconditioner: ``"additive"`` (Jacobi plus a coarse correction on aggregates),
        ``"two_level"`` (Jacobi-smoothed multiplicative) or ``"jacobi"``
        (:func:`jaxmps.numerics.ppe.multilevel`).
      ppe_pack: pack the PPE's inner-inner pairs within the Laplacian radius into
        ``ppe_width`` columns once per step (:func:`jaxmps.ppe.compact`) so that every CG
        matvec reads a narrower table. Packing costs about as much as ten matvecs of the full
        table: it pays for large systems (many CG iterations, a table outside the cache), not
        for small ones (cases pack above 10,000 particles; ``docs/results/``).
      coarse_cell: aggregate size of the two-level preconditioner, in units of l0.
      coarse_capacity: number of coarse unknowns (occupied aggregates) it can hold (the coarse
        matrix is dense: inverting it costs ~capacity^3 flops at each refresh).
      coarse_refresh: pressure solves between rebuilds of the coarse level
        (:func:`jaxmps.ppe.refresh`); 1 rebuilds it at every step.
      coarse_levels: capacities of the coarser grids of a multilevel coarse solve, each
        aggregating 2 x 2 cells of the one before (:func:`jaxmps.ppe.grid_hierarchy`); empty:
        the level of ``coarse_cell`` / ``coarse_capacity`` is solved exactly (dense). Needs
        ``coarse_cell >= re_lap``.
      motions: prescribed wall motions (:class:`jaxmps.wavemaker.Motion` strategies, e.g. a
        piston paddle); empty for fixed walls, which leaves the step exactly as before.
      solid: the elastic body (:class:`jaxmps.elastic.SolidModel`: slots, sub-steps, plane,
        coupling), or None.
      batch_axis: name of the ``vmap`` axis the step runs under (:mod:`jaxmps.ensemble` sets
        it), or None. Under ``vmap`` a ``lax.cond`` whose predicate differs between members
        becomes a select that runs both branches; with the axis named, the neighbour-table
        rebuild is decided once for the whole batch (any member's skin exceeded), so it stays
        a real branch.
    """

    l0: float
    capacity: int
    domain_lo: tuple[float, ...]
    domain_hi: tuple[float, ...]
    model: Any = None  # the PressureModel strategy object (jaxmps.models)
    re_pnd: float = 2.1
    re_grad: float = 2.1
    re_lap: float = 3.1
    re_hat: float = 0.0
    skin: float = 0.45
    max_neighbors: int = 48
    cell_capacity: int = 24
    clamp_negative: bool = True
    collision: bool = True
    shifting: bool = False
    velocity_filter: bool = False
    grad_correction: bool = False
    div_correction: bool = False
    density: Density = Density.PND
    cg_tol: float = 1e-8
    cg_maxiter: int = 1000
    courant_max: float = 1.0
    out_of_domain: OutOfDomain = OutOfDomain.STOP
    preconditioner: Preconditioner = Preconditioner.ADDITIVE
    ppe_pack: bool = True
    coarse_cell: float = 4.0
    coarse_capacity: int = 256
    coarse_refresh: int = 8
    coarse_levels: tuple[int, ...] = ()
    dim: int = 2
    motions: tuple = ()
    solid: Any = None
    batch_axis: str | tuple[str, ...] | None = None
    table_rows: int | None = None
    lattice: Lattice = Lattice.SQUARE

    @property
    def rows(self) -> int:
        """Slots with a neighbour-table row, R (the first R slots; the rest are dummies)."""
        return self.capacity if self.table_rows is None else self.table_rows

    @property
    def r_max(self) -> float:
        """Largest operator radius, m."""
        return max(self.re_pnd, self.re_grad, self.re_lap) * self.l0

    @property
    def cutoff(self) -> float:
        """Neighbour-list radius r_max + skin, m."""
        return self.r_max + self.skin * self.l0

    @property
    def re_near(self) -> float:
        """Radius of the short-range operators (PND, gradient, divergence, collisions, shifting),
        in units of l0: the larger of re_pnd, re_grad and 1 (the collision distance's upper
        bound, ``Params.collision_ratio`` <= 1)."""
        return max(self.re_pnd, self.re_grad, 1.0)

    @property
    def near_cutoff(self) -> float | None:
        """Radius of the near table, (re_near + skin) l0 in m, or None when the short-range
        operators reach as far as the Laplacian (one table serves all)."""
        if self.re_near >= max(self.re_pnd, self.re_grad, self.re_lap):
            return None
        return (self.re_near + self.skin) * self.l0

    @property
    def near_width(self) -> int:
        """Columns of the near table (:func:`jaxmps.neighbors.build`), sized with the full table
        so that growing ``max_neighbors`` grows it: K times the ratio of the lattice counts N0
        at the two cutoffs, 5 % over (K = 48 at the default radii gives 28)."""
        if self.near_cutoff is None:
            return self.max_neighbors
        n_near = lattice_reference(self.near_cutoff / self.l0, self.dim, self.lattice)["N0"]
        n_cut = lattice_reference(self.cutoff / self.l0, self.dim, self.lattice)["N0"]
        w = int(4 * math.ceil(round(1.05 * self.max_neighbors * n_near / max(n_cut, 1.0), 6) / 4))
        return min(self.max_neighbors, max(w, 4))

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Number of cells per axis (cell size >= cutoff)."""
        return tuple(
            max(1, int(math.floor((hi - lo) / self.cutoff)))
            for lo, hi in zip(self.domain_lo, self.domain_hi)
        )

    @property
    def coarse_capacities(self) -> tuple[int, ...]:
        """Compact cells of every coarse level, finest first (the last is solved densely)."""
        return (self.coarse_capacity,) + tuple(self.coarse_levels)

    @property
    def coarse_shape(self) -> tuple[int, ...]:
        """Aggregate grid of the two-level preconditioner over the domain."""
        h = self.coarse_cell * self.l0
        return tuple(int(math.ceil((hi - lo) / h)) + 1
                     for lo, hi in zip(self.domain_lo, self.domain_hi))

    @property
    def ppe_width(self) -> int:
        """Columns of the packed PPE table (:func:`jaxmps.ppe.compact`): the inner-inner pairs
        within the Laplacian radius, sized with the neighbour table so that growing
        ``max_neighbors`` grows it (auto sizes: 1.2x the lattice count N0 at re_lap)."""
        n_lap = lattice_reference(self.re_lap, self.dim, self.lattice)["N0"]
        n_cut = lattice_reference(self.cutoff / self.l0, self.dim, self.lattice)["N0"]
        w = int(4 * math.ceil(0.92 * self.max_neighbors * n_lap / max(n_cut, 1.0) / 4))
        return min(self.max_neighbors, max(w, 4))

    def reference(self, which: str) -> dict[str, float]:
        """Lattice n0 / lambda / N0 for ``which`` in {"pnd", "grad", "lap"}."""
        return lattice_reference(getattr(self, f"re_{which}"), self.dim, self.lattice)

    @property
    def n0_pnd(self) -> float:
        return self.reference("pnd")["n0"]

    @property
    def n0_grad(self) -> float:
        return self.reference("grad")["n0"]

    @property
    def hat_kernel(self) -> float | None:
        """Radius of the gradient's neighbourhood-minimum term in l0 when it has its own kernel
        (``re_hat`` in (1, re_grad)), else None (one kernel, re_grad)."""
        return self.re_hat if self.re_hat and self.re_hat != self.re_grad else None

    @property
    def n0_hat(self) -> float:
        """Lattice number density at :attr:`hat_kernel` (re_grad's without one)."""
        return lattice_reference(self.hat_kernel or self.re_grad, self.dim, self.lattice)["n0"]

    @property
    def n0_density(self) -> float:
        """Lattice sum of the Wendland kernel at re_pnd (the :attr:`Density.WENDLAND` reference)."""
        return self.reference("pnd")["n0_wendland"]

    @property
    def n0_lap(self) -> float:
        return self.reference("lap")["n0"]

    @property
    def lam(self) -> float:
        """Laplacian lambda, m^2."""
        return self.reference("lap")["lam"] * self.l0**2

    @property
    def N0(self) -> float:
        return self.reference("pnd")["N0"]

    def replace(self, **changes) -> StaticConfig:
        return dataclasses.replace(self, **changes)
