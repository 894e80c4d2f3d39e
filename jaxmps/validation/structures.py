"""Elastic-structure validations: a cantilever under its own weight against beam theory, the
Turek & Hron (2006) CSM3 benchmark, and the reef structure's force balance Fw = Fs.
"""
from __future__ import annotations

import numpy as np

from jaxmps import data
from jaxmps.analysis import signals
from jaxmps.cases import make_case
from jaxmps.run.driver import simulate
from jaxmps.solid.beam import cantilever_theory
from jaxmps.validation.registry import Validation, register
from jaxmps.validation.report import Quantity, Result, Tier, case_settings, new_figure, save_figure

#: particles across the beam of each tier (L/T = 6, T = 0.05 m)
CANTILEVER_ACROSS = {Tier.CI: 10, Tier.FULL: 20}


def measure_cantilever(tier: Tier, out: str) -> Result:
    """Tip of a 0.30 x 0.05 m beam (E = 1e7 Pa) released straight under gravity: the static
    deflection (mean over whole periods) against Euler-Bernoulli times Timoshenko's shear factor,
    and the first frequency against Euler-Bernoulli."""
    n = CANTILEVER_ACROSS[tier]
    case = make_case("cantilever", solid_dx=0.05 / n, E=1e7, solid_cfl=0.5)
    th = cantilever_theory(0.30, 0.05, 1e7, 0.3, 1000.0)
    run = simulate(case, t_end=5.0 / th["frequency"], every=10**6, keep_frames=False)
    t, tip = (np.asarray(v, float) for v in run.probes["tip_displacement"])
    o = signals.oscillation(t, tip[:, 1])
    src = "beam theory (Euler-Bernoulli; Timoshenko's shear factor for the deflection)"
    q = [Quantity("deflection", -o["mean"], th["deflection"] * th["timoshenko_factor"], units="m",
                  target=0.02, tolerance=0.01 * th["deflection"], source=src),
         Quantity("frequency", o["frequency"], th["frequency"], units="Hz", target=0.03,
                  tolerance=0.01 * th["frequency"], source=src)]
    fig, ax = new_figure(1, 1, (6.0, 3.2))
    ax[0, 0].plot(t, -tip[:, 1], "C0-", label=f"jaxmps, {n} across")
    ax[0, 0].axhline(th["deflection"] * th["timoshenko_factor"], color="k", ls="--", lw=0.8, label="static, theory")
    ax[0, 0].set(xlabel="t (s)", ylabel="tip deflection (m)")
    ax[0, 0].legend(fontsize=8)
    return Result("cantilever", "Cantilever (L/T = 6) released under gravity, against beam theory", tier,
                  {"solid_dx": 0.05 / n, "dt": float(case.params.dt)}, q, save_figure(fig, out, "cantilever"))


def measure_csm3(tier: Tier, out: str) -> Result:
    """Turek & Hron (2006) CSM3: the flag (0.351 x 0.02 m, St Venant-Kirchhoff, mu = 0.5 MPa,
    nu = 0.4, rho = 1000 kg/m^3) under g = 2 m/s^2: mean, amplitude and frequency of uy at point A
    after the first period, against the benchmark's table; 5 particles across."""
    mu, nu = 0.5e6, 0.4
    case = make_case("cantilever", length=0.351, thickness=0.02, solid_dx=0.004, E=2 * mu * (1 + nu),
                     poisson=nu, rho_s=1000.0, gz=-2.0, dt=0.005, solid_cfl=0.5)
    run = simulate(case, t_end=10.0, every=10**6, keep_frames=False)
    t, tip = (np.asarray(v, float) for v in run.probes["tip_displacement"])
    _, trace = data.load("turek_hron_2006_csm3_pointA")
    src = "Turek & Hron (2006), CSM3 table"
    q = []
    for comp, k in (("ux_A", 0), ("uy_A", 1)):
        ref = _csm3_row(comp)
        late = t > 1.0 / ref["frequency_hz"]
        u = tip[late, k]
        mean, amp = 0.5 * (u.max() + u.min()), 0.5 * (u.max() - u.min())
        f = signals.oscillation(t[late], u)["frequency"]
        q += [Quantity(f"{comp}_mean", mean, ref["mean"], units="m", target=0.10, tolerance=0.05 * abs(ref["mean"]),
                       source=src),
              Quantity(f"{comp}_amplitude", amp, ref["amplitude"], units="m", target=0.10,
                       tolerance=0.05 * abs(ref["amplitude"]), source=src)]
        if comp == "uy_A":
            q.append(Quantity("frequency", f, ref["frequency_hz"], units="Hz", target=0.05,
                              tolerance=0.02 * ref["frequency_hz"], source=src))
    fig, ax = new_figure(1, 1, (6.5, 3.2))
    ax[0, 0].plot(t, tip[:, 1], "C0-", label="jaxmps")
    ax[0, 0].plot(trace[:, 0], trace[:, 2], "k-", lw=0.8, label="Turek & Hron (2006)")
    ax[0, 0].set(xlabel="t (s)", ylabel="uy at A (m)")
    ax[0, 0].legend(fontsize=8)
    return Result("csm3", "Turek & Hron (2006) CSM3 elastic flag under gravity", tier,
                  {"solid_dx": 0.004, "dt": 0.005}, q, save_figure(fig, out, "csm3"))


def _csm3_row(quantity: str) -> dict[str, float]:
    _, rows = data.rows("turek_hron_2006_benchmark_values")
    for row in rows:
        if row["case"] == "CSM3" and row["quantity"] == quantity:
            return {k: float(row[k]) for k in ("mean", "amplitude", "frequency_hz")}
    raise KeyError(f"no CSM3 row {quantity!r} in the Turek & Hron table")


REEF = {Tier.CI: (dict(dx=0.02, dt=2e-3), 0.16), Tier.FULL: (dict(dx=0.02, dt=2e-3), 5.5)}


def measure_reef(tier: Tier, out: str) -> Result:
    """The study's structure on the reef, hit by the H = 0.07 m solitary wave (IP1, the
    conservative coupling): the force the fluid exerts (Fw, summed pair by pair) against the
    load the structure receives (Fs) — equal to round-off by construction — and the peak force
    and tip displacement (reported)."""
    keys, t_end = REEF[tier]
    case = make_case("reef_fsi", model="ip1", coupling="conservative", **keys)
    run = simulate(case, t_end=t_end, every=10**6, keep_frames=False)
    t, fw = (np.asarray(v, float) for v in run.probes["Fw"])
    fs = np.asarray(run.probes["Fs"][1], float)
    tip = np.asarray(run.probes["tip_displacement"][1], float)
    scale = max(1.0, float(np.max(np.abs(fw))))
    q = [Quantity("Fw_minus_Fs", float(np.max(np.abs(fw - fs))) / scale, 0.0, relative=False, target=1e-9,
                  tolerance=1e-9, source="Newton's third law (the conservative coupling)"),
         Quantity("Fw_peak", float(np.max(fw)), None, units="N/m"),
         Quantity("tip_dx_peak", float(np.max(np.abs(tip[:, 0]))), None, units="m")]
    fig, ax = new_figure(1, 1, (6.5, 3.2))
    ax[0, 0].plot(t, fw, "C0-", label="Fw (fluid side)")
    ax[0, 0].plot(t, fs, "C1--", label="Fs (structure side)")
    ax[0, 0].set(xlabel="t (s)", ylabel="horizontal force (N/m)")
    ax[0, 0].legend(fontsize=8)
    return Result("reef_fsi", "The study's elastic structure on the reef: Fw = Fs and the wave load", tier,
                  case_settings(case), q, save_figure(fig, out, "reef_fsi"))


register(
    Validation("cantilever", "cantilever vs beam theory", measure_cantilever),
    Validation("csm3", "Turek & Hron CSM3", measure_csm3, tiers=(Tier.FULL,)),
    Validation("reef_fsi", "reef structure force balance", measure_reef),
)
