"""Free-surface flow validations: the dam-break surge front (Koshizuka & Oka 1996), the wall
pressures of Lobovsky et al. (2014) and Buchner (2002), a solitary wave against first-order theory
and a standing wave against linear theory.
"""
from __future__ import annotations

import math

import numpy as np

from jaxmps import data
from jaxmps.analysis import signals, waves
from jaxmps.cases import make_case
from jaxmps.core.constants import G
from jaxmps.run.driver import simulate
from jaxmps.validation.registry import Validation, register
from jaxmps.validation.report import Quantity, Result, Tier, case_settings, new_figure, save_figure

# ------------------------------------------------------------------------------------------------
# dam-break surge front

FRONT_DX = {Tier.CI: 0.04, Tier.FULL: 0.01}
KOSHIZUKA = "Koshizuka & Oka (1996), MPS surge front (digitised by PySPH)"


#: the surge front of Koshizuka & Oka's (1996) MPS calculation, and Martin & Moyce's (1952)
#: measured one for the same column shape (n^2 = 2): bundled data sets
KOSHIZUKA_OKA, MARTIN_MOYCE = "koshizuka_oka_1996_surge_mps", "martin_moyce_1952_surge_n2_2"


def front_time_errors(t, front, L: float, tank_width: float, dx: float,
                      reached_only: bool = False, reference: str = KOSHIZUKA_OKA) -> np.ndarray:
    """Relative errors |T - T_ref| / T_ref of the times at which the surge front (``front``, m,
    at times ``t``, s) passes each Z = z/L of the ``reference`` data set (Koshizuka & Oka 1996 by
    default, or :data:`MARTIN_MOYCE`), T = t sqrt(2g/L), on the front's monotone envelope, for
    1.1 < Z < (tank_width - 1.5 dx) / L. ``reached_only`` drops the reference points beyond the
    farthest front (a run that stopped early)."""
    T, Z = t * math.sqrt(2 * G / L), np.maximum.accumulate(np.asarray(front) / L)
    _, ref = data.load(reference)
    use = (ref[:, 1] > 1.1) & (ref[:, 1] < (tank_width - 1.5 * dx) / L)
    if reached_only:
        use &= ref[:, 1] <= Z.max()
    return np.abs(np.interp(ref[use, 1], Z, T) - ref[use, 0]) / ref[use, 0]


def measure_front(tier: Tier, out: str) -> Result:
    """Surge front Z = z/L against T = t sqrt(2g/L) of the L = 0.4 m column (the study's case),
    BP with the study's settings: the mean relative error of the time at which the front passes
    each reference Z (the front's monotone envelope), up to 1.5 dx before the far wall."""
    dx = FRONT_DX[tier]
    case = make_case("dam_break", model="bp", dx=dx)
    run = simulate(case, t_end=0.5, every=10**6, keep_frames=False)
    L = case.settings["column_width"]
    t, f = (np.asarray(a, float) for a in run.probes["front"])
    T, Z = t * math.sqrt(2 * G / L), np.maximum.accumulate(f / L)
    _, ref = data.load(KOSHIZUKA_OKA)
    rel = front_time_errors(t, f, L, case.settings["tank_width"], dx)
    q = [Quantity("front_time_mean_error", float(rel.mean()), 0.0, relative=False, target=0.08,
                  tolerance=0.03, source=KOSHIZUKA),
         Quantity("front_time_max_error", float(rel.max()), 0.0, relative=False, tolerance=0.05, source=KOSHIZUKA)]
    fig, ax = new_figure(1, 1, (5.5, 4.0))
    ax[0, 0].plot(T, Z, "C0-", label=f"jaxmps BP dx = {dx:g} m")
    ax[0, 0].plot(ref[:, 0], ref[:, 1], "k.", ms=4, label="Koshizuka & Oka (1996)")
    ax[0, 0].set(xlabel="T = t sqrt(2g/L)", ylabel="Z = z/L")
    ax[0, 0].legend(fontsize=8)
    return Result("dam_break_front", "Dam-break surge front of the study's column (L = 0.4 m) against "
                  "Koshizuka & Oka (1996)", tier, case_settings(case), q, save_figure(fig, out, "dam_break_front"))


# ------------------------------------------------------------------------------------------------
# impact pressures

PRESSURE_DX = {Tier.CI: 0.04, Tier.FULL: 0.02}
#: (preset, probes and data sets, t* end, the pressure model's extra keys)
EXPERIMENT_SENSORS = {
    "lobovsky_h300": ((("wall_pressure_1", "lobovsky_2014_h300_p1"), ("wall_pressure_3", "lobovsky_2014_h300_p3"),
                       ("wall_pressure_4", "lobovsky_2014_h300_p4")), 6.0,
                      "Lobovsky et al. (2014) H = 300 mm, experiment (digitised by PySPH)"),
    "buchner_2002": ((("wall_pressure_1", "buchner_2002_pressure_p1_trixi"),), 6.0,
                     "Buchner (2002) P1, experiment (extracted by TrixiParticles.jl)"),
}


def measure_pressure(preset: str):
    def measure(tier: Tier, out: str) -> Result:
        """Wall-pressure sensors against the experiment in p* = p/(rho g H), t* = t sqrt(g/H):
        arrival (first crossing of p* = 0.1), first peak within 0.6 t* of it, the plateau mean
        over t* 4-5.5 and the rms difference of the 0.05 t* moving average over t* 2 to the end;
        IP1 with the study's settings (Khayyer & Gotoh's a0, a1, a2)."""
        sensors, t_star_end, source = EXPERIMENT_SENSORS[preset]
        dt = 5e-4 if preset == "buchner_2002" else None
        case = make_case("dam_break", preset=preset, model="ip1", dx=PRESSURE_DX[tier],
                         **({"dt": dt} if dt else {}))
        H = case.settings["column_height"]
        ts, rho_gH = math.sqrt(H / G), 1000.0 * G * H
        run = simulate(case, t_end=t_star_end * ts, every=10**6, keep_frames=False)
        feats = dict(threshold=0.1, peak_window=0.6, plateau=(4.0, 5.5), noise_window=0.2)
        q = []
        fig, ax = new_figure(len(sensors), 1, (6.5, 2.2 * len(sensors)))
        for a, (probe, name) in zip(ax[:, 0], sensors):
            t, p = (np.asarray(v, float) for v in run.probes[probe])
            _, ref = data.load(name)
            fm = signals.trace_features(t / ts, p / rho_gH, **feats)
            fr = signals.trace_features(ref[:, 0], ref[:, 1], **feats)
            sel = (ref[:, 0] >= 2.0) & (ref[:, 0] <= min(t_star_end, t[-1] / ts))
            ps = signals.moving_average(t / ts, p / rho_gH, 0.05)
            rms = float(np.sqrt(np.mean((np.interp(ref[sel, 0], t / ts, ps) - ref[sel, 1]) ** 2)))
            tag = probe.replace("wall_pressure_", "p")
            q += [Quantity(f"{tag}_arrival", fm["arrival"], fr["arrival"], units="t*", relative=False,
                           target=0.1, tolerance=0.15, source=source),
                  Quantity(f"{tag}_first_peak", fm["peak"], fr["peak"], units="p*", tolerance=0.5 * fr["peak"],
                           source=source),
                  Quantity(f"{tag}_plateau", fm["plateau"], fr["plateau"], units="p*", target=0.10,
                           tolerance=0.15 * abs(fr["plateau"]), source=source),
                  Quantity(f"{tag}_rms", rms, 0.0, units="p*", relative=False, tolerance=0.15, source=source)]
            a.plot(t / ts, p / rho_gH, "C0-", lw=0.4, alpha=0.6, label="jaxmps IP1")
            a.plot(t / ts, ps, "C0-", lw=1.2, label="0.05 t* average")
            a.plot(ref[:, 0], ref[:, 1], "k-", lw=1, label="experiment")
            a.set(xlim=(1.5, t_star_end), ylim=(-0.5, 3.0), ylabel=f"p* ({tag})")
        ax[0, 0].legend(fontsize=7)
        ax[-1, 0].set_xlabel("t* = t sqrt(g/H)")
        return Result(preset, f"Dam-break wall pressure, {source}", tier, case_settings(case), q,
                      save_figure(fig, out, preset))
    return measure


# ------------------------------------------------------------------------------------------------
# waves

SOLITARY = {
    # (case keys, t_end s, gauges (x_a, x_b) m)
    Tier.CI: (dict(dx=0.025, dt=2.5e-3, model="ip1", H=0.07, flume_length=2.6, gauges=(1.0, 1.8),
                   paddle_law="goring"), 2.3, (1.0, 1.8)),
    Tier.FULL: (dict(dx=0.01, preset="corrected", model="ip1", H=0.05, flume_length=6.0, gauges=(4.0,)),
                5.0, (2.0, 4.0)),
}


def measure_solitary(tier: Tier, out: str) -> Result:
    """Volume-gauge crest at x_a (the target; the study's gauge is at 2 m) and x_b (reported: the
    wave loses height as it travels), and the celerity x_a -> x_b, against the paddle law's
    first-order solitary wave (crest H, celerity sqrt(g (h + H)))."""
    keys, t_end, (xa, xb) = SOLITARY[tier]
    case = make_case("solitary_wave", **keys)
    run = simulate(case, t_end=t_end, every=10**6, keep_frames=False)
    s = case.settings
    H, h, th = s["H"], s["depth_built"], s["wave_theory"]
    name = {x: n for n, x in [("volume_WH", 2.0)] + [(f"volume_{i}", x) for i, x in enumerate(s["gauges"], 1)]}
    t, ea = (np.asarray(v, float) for v in run.probes[name[xa]])
    eb = np.asarray(run.probes[name[xb]][1], float)
    m = waves.wave_metrics(t, ea, eb, xa, xb, H, h, theory=th)
    mb = waves.profile_metrics(t, eb, H, h, theory=th)
    src = "first-order solitary wave of the paddle law (Rayleigh 1876 / Boussinesq 1871)"
    q = [Quantity(f"crest_at_{xa:g}m", m["crest"], H, units="m", target=0.05, tolerance=0.05 * H, source=src),
         Quantity(f"crest_at_{xb:g}m", mb["crest"], H, units="m", tolerance=0.05 * H, source=src),
         Quantity("celerity", m["celerity"], m["celerity_theory"], units="m/s", target=0.03,
                  tolerance=0.03 * m["celerity_theory"], source=src)]
    fig, ax = new_figure(1, 1, (6.5, 3.5))
    ax[0, 0].plot(t, ea, "C0-", label=f"x = {xa:g} m")
    ax[0, 0].plot(t, eb, "C1-", label=f"x = {xb:g} m")
    ax[0, 0].axhline(H, color="k", ls="--", lw=0.8, label="H")
    ax[0, 0].set(xlabel="t (s)", ylabel="eta (m), volume gauges")
    ax[0, 0].legend(fontsize=8)
    return Result("solitary_wave", f"Solitary wave H = {H:g} m on h = {h:g} m from the {s['paddle_law']} paddle",
                  tier, case_settings(case), q, save_figure(fig, out, "solitary_wave"))


STANDING_DX = {Tier.CI: 0.02, Tier.FULL: 0.01}


def measure_standing(tier: Tier, out: str) -> Result:
    """Mode-1 sloshing released from rest: the first zero crossing and trough of the mode
    amplitude against linear theory a(t) = a cos(omega t) (the viscous decay at nu = 1e-6 m^2/s
    is below 0.1 % a period), IP1 with the corrected gradient and no artificial pressure (the
    documented setting that keeps the wave's period)."""
    case = make_case("standing_wave", dx=STANDING_DX[tier], a=0.02 if tier == Tier.CI else 0.01,
                     model="ip1", grad_correction=1.0, p_art=0.0)
    T = case.settings["period"]
    run = simulate(case, t_end=1.3 * T, every=10**6, keep_frames=False)
    t, a = (np.asarray(v, float) for v in run.probes["mode"])
    t, a = np.concatenate([[0.0], t]), np.concatenate([[case.settings["a_built"]], a])
    m = waves.standing_wave_metrics(t, a, T)
    src = "linear theory, omega^2 = g k tanh(k h)"
    q = [Quantity("first_zero", m["first_zero"], 1.0, units="T/4", target=0.01, tolerance=0.05, source=src),
         Quantity("period_ratio", m["period_ratio"], 1.0, target=0.01, tolerance=0.05, source=src),
         Quantity("trough", m["trough"], -1.0, units="a0", target=0.05, tolerance=0.1, source=src),
         Quantity("peak_after_one_period", m["peak"], 1.0, units="a0", target=0.05, tolerance=0.1, source=src)]
    fig, ax = new_figure(1, 1, (6.0, 3.5))
    ax[0, 0].plot(t / T, a / a[0], "C0-", label="jaxmps")
    ax[0, 0].plot(t / T, np.cos(2 * np.pi * t / T), "k--", lw=0.8, label="linear theory")
    ax[0, 0].set(xlabel="t / T", ylabel="mode amplitude / a0")
    ax[0, 0].legend(fontsize=8)
    return Result("standing_wave", "Mode-1 standing wave in a 0.4 m tank, h = 0.2 m", tier,
                  case_settings(case), q, save_figure(fig, out, "standing_wave"))


register(
    Validation("dam_break_front", "surge front vs Koshizuka & Oka (1996)", measure_front),
    Validation("lobovsky_h300", "wall pressures vs Lobovsky et al. (2014)", measure_pressure("lobovsky_h300")),
    Validation("buchner_2002", "wall pressure P1 vs Buchner (2002)", measure_pressure("buchner_2002")),
    Validation("solitary_wave", "solitary-wave crest and celerity", measure_solitary),
    Validation("standing_wave", "standing-wave period and amplitude", measure_standing),
)
