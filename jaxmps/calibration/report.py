"""The calibration's report: ``calibration.json`` (settings, history, per-realisation traces,
loss slices) and the figures ``loss.png`` (history and slices) and ``trace.png`` (reference,
each realisation and their mean, at the start and at the fit)."""
from __future__ import annotations

import json
import os

from jaxmps.calibration.fit import CalibrationResult


def report(result: CalibrationResult, out: str, *, scale: float | None = None,
           time_scale: float | None = None) -> list[str]:
    """Write ``calibration.json``, ``loss.png`` and ``trace.png`` into the folder ``out``.

    ``scale`` / ``time_scale`` (e.g. rho g H and sqrt(H/g)) draw the trace on p*, t* axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(out, exist_ok=True)
    paths = [os.path.join(out, n) for n in ("calibration.json", "loss.png", "trace.png")]
    with open(paths[0], "w") as f:
        json.dump(result.to_json(), f, indent=1)
    n_sl = len(result.slices)
    fig, axes = plt.subplots(1, 1 + n_sl, figsize=(4.5 * (1 + n_sl), 3.3), squeeze=False)
    ax = axes[0, 0]
    ax.semilogy([h["loss"] for h in result.history], "o-", ms=3, label="mean")
    n_real = len(result.history[0]["losses"])
    if n_real > 1:
        for r in range(n_real):
            ax.semilogy([h["losses"][r] for h in result.history], lw=0.5, alpha=0.5)
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss")
    ax.set_title("calibration: " + ", ".join(result.fit))
    for ax, (k, sl) in zip(axes[0, 1:], result.slices.items()):
        ax.plot(sl["values"], sl["loss"], "o-", ms=3)
        ax.axvline(result.best[k], color="k", lw=0.6, ls="--")
        ax.set_xlabel(k)
        ax.set_ylabel("mean loss")
        ax.set_title(f"slice through the fit ({k})")
    fig.tight_layout()
    fig.savefig(paths[1], dpi=120)
    plt.close(fig)
    ps, ts = scale or 1.0, time_scale or 1.0
    n = len(result.probes)
    fig, axes = plt.subplots(n, 1, figsize=(7, 3.0 * n), squeeze=False)
    mt = result.members["times"]
    for ax, pr in zip(axes[:, 0], result.probes):
        ax.plot(result.times / ts, result.reference[pr] / ps, "k-", lw=2, label="reference")
        for which, colour in (("initial", "C0"), ("best", "C1")):
            if len(mt) > 1:
                for t, v in zip(mt, result.members[which][pr]):
                    ax.plot(t / ts, v / ps, color=colour, lw=0.4, alpha=0.35)
        ax.plot(result.times / ts, result.trace_initial[pr] / ps, "C0", lw=0.9,
                label="start " + " ".join(f"{k}={v:.4g}" for k, v in result.initial.items()))
        ax.plot(result.times / ts, result.trace_best[pr] / ps, "C1", lw=0.9,
                label="fitted " + " ".join(f"{k}={v:.4g}" for k, v in result.best.items()))
        ax.set_ylabel(("p*" if scale else "p (Pa)") + f"  [{pr}]")
        ax.legend(fontsize=7, title=f"mean of {len(mt)} realisations" if len(mt) > 1 else None,
                  title_fontsize=7)
    axes[-1, 0].set_xlabel("t*" if time_scale else "t (s)")
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths
