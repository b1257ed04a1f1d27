"""The figures of ``friwalk reproduce`` (matplotlib, Agg backend; no GUI)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from friwalk_mj.loop import RunResult
from friwalk_mj.reproduce.experiments import ReproduceConfig
from friwalk_mj.runner import path_polyline
from friwalk_mj.scenarios import Scenario


def paper_figures(
    out: Path,
    base: Mapping[str, Scenario],
    guided: Mapping[str, RunResult],
    unguided: Mapping[str, RunResult],
    limits: Sequence[Mapping[str, Any]],
    ratios: Sequence[Mapping[str, Any]],
) -> None:
    """Figs. 5-8 of the paper, the holding limit and the time ratio, as PNG files in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loose, tight, unco = "paper-cooperative", "paper-cooperative-tight", "paper-uncooperative"
    path_xy = path_polyline(base[loose].path.build())

    def path_axes(ax: Any) -> None:
        ax.plot(path_xy[:, 0], path_xy[:, 1], color="black", lw=3, label="desired path")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    path_axes(ax)
    s = unguided[loose].series
    ax.plot(s["x"], s["y"], color="gray", lw=1, alpha=0.4, label="no guidance")
    for name, style, label in ((loose, "-", "T_d = 0.5"), (tight, "--", "T_d = 0.02")):
        s = guided[name].series
        ax.plot(s["x"], s["y"], style, lw=1.2, label=f"guided, {label}")
    ax.set_title("Fig. 5: desired and travelled paths (MuJoCo, cooperative person)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig5_paths.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, (name, label) in zip(axes, ((loose, "T_d = 0.5"), (tight, "T_d = 0.02")), strict=True):
        s = guided[name].series
        ax.plot(s["t"], s["level_left"] * 0.1, lw=0.8, label="left")
        ax.plot(s["t"], s["level_right"] * 0.1, lw=0.8, label="right")
        ax.set_ylabel("b^b [N m s/rad]")
        ax.set_title(f"Fig. 6: braking, {label}", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out / "fig6_brakes.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, (name, T_d) in zip(axes, ((loose, 0.5), (tight, 0.02)), strict=True):
        s = guided[name].series
        ax.semilogy(
            s["t"], np.maximum(s["V"], 1e-6), lw=0.9, label="V = (l^2 + theta~^2)/2 on the path"
        )
        ax.axhline(T_d, color="red", ls="--", lw=1, label=f"T_d = {T_d}")
        ax.set_ylabel("V")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title("Fig. 7: comfort function V", fontsize=10)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(out / "fig7_V.png", dpi=110)
    plt.close(fig)

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    path_axes(ax1)
    s = unguided[unco].series
    ax1.plot(s["x"], s["y"], color="gray", lw=1, alpha=0.4, label="no guidance")
    s = guided[unco].series
    ax1.plot(s["x"], s["y"], lw=1.2, label="guided, T_d = 0.5")
    ax1.set_aspect("equal", adjustable="box")
    ax1.set_xlim(-2.0, float(path_xy[:, 0].max()) + 2.0)
    ax1.set_ylim(float(path_xy[:, 1].min()) - 4.0, float(path_xy[:, 1].max()) + 4.0)
    ax1.legend(loc="best", fontsize=8)
    ax1.set_title("Fig. 8a: uncooperative person", fontsize=10)
    ax2.semilogy(s["t"], np.maximum(s["V"], 1e-6), lw=0.9, label="V")
    ax2.axhline(0.5, color="red", ls="--", lw=1, label="T_d = 0.5")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("V")
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(fontsize=8)
    ax2.set_title("Fig. 8b: V, uncooperative person", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "fig8_uncooperative.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    speeds = [row["speed_m_s"] for row in limits]
    ax.plot(speeds, [row["largest_push_held_Nm"] for row in limits], "o-", label="largest held")
    lost = [row for row in limits if row["first_push_lost_Nm"] is not None]  # else no point
    ax.plot(
        [row["speed_m_s"] for row in lost],
        [row["first_push_lost_Nm"] for row in lost],
        "x--",
        alpha=0.6,
        label="first lost",
    )
    ax.set_xlabel("person's desired walking speed [m/s]")
    ax.set_ylabel("uncooperative turning push A [N m]")
    ax.set_title("Holding limit of the viscous brakes (MuJoCo)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "holding_limit.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    ks = [row["k5"] for row in ratios]
    ax.semilogx(
        ks, [row["ratio"] if row["ratio"] else np.nan for row in ratios], "o-", label="ours"
    )
    ax.axhline(32 / 25, color="red", ls="--", lw=1, label="paper 32 s / 25 s")
    ax.set_xlabel("person's speed gain k5 [1/s]")
    ax.set_ylabel("completion time, T_d = 0.02 over T_d = 0.5")
    ax.set_title("How the person regulates speed sets the time ratio", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "time_ratio.png", dpi=110)
    plt.close(fig)


def brake_figures(
    out: Path,
    viscous: Sequence[Mapping[str, Any]],
    friction: Sequence[Mapping[str, Any]],
    walk: Mapping[str, Any],
    config: ReproduceConfig,
) -> None:
    """The holding limit by brake model and the walk time against the push, as PNG files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for rows, label in ((viscous, "viscous brake (paper)"), (friction, "friction brake")):
        ax.plot(
            [r["speed_m_s"] for r in rows],
            [r["largest_push_held_Nm"] for r in rows],
            "o-",
            label=label,
        )
    ax.set_xlabel("person's desired walking speed [m/s]")
    ax.set_ylabel("largest uncooperative push held A [N m]")
    ax.set_title(
        f"Holding limit by brake model (friction capacity {config.friction_capacity} N m)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "holding_limit_by_brake.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    for brake, color in (("viscous", "C0"), ("friction", "C1")):
        pushes = walk["pushes_Nm"]
        times = [w["completion_time_s"] or np.nan for w in walk[brake]]
        ax.semilogy(pushes, times, "o-", color=color, label=f"{brake} brake, completed")
        stalled = [(p, w["sim_time_s"]) for p, w in zip(pushes, walk[brake], strict=True)
                   if w["completion_time_s"] is None and w["held"]]  # fmt: skip
        if stalled:
            ax.semilogy(*zip(*stalled, strict=True), "^", color=color, ms=9,
                        label=f"{brake}: held, not completed by then")  # fmt: skip
    ax.axhline(500, color="red", ls="--", lw=1, label="paper: over 500 s")
    ax.set_xlabel("uncooperative turning push A [N m]")
    ax.set_ylabel("time to complete the path [s] (gaps: lost)")
    ax.set_title("Walk time against the uncooperative push (MuJoCo)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "walk_time_vs_push.png", dpi=110)
    plt.close(fig)
