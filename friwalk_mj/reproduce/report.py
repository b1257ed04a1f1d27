"""The results table of ``friwalk reproduce``, beside the paper's numbers, as Markdown."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

PAPER_TIMES = {
    "paper-cooperative": "25 s",
    "paper-cooperative-tight": "32 s",
    "paper-uncooperative": "> 500 s",
}


def _largest_held(row: Mapping[str, Any]) -> str:
    """A holding limit's cell: the largest push held, or a lower bound when no push tried was
    lost (the search's upper end was held)."""
    held = f"{row['largest_push_held_Nm']:.3f}"
    if row["first_push_lost_Nm"] is None:
        return f">= {held} (none lost; the search's upper end {row['search_upper_end_Nm']:.2f})"
    return held


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{digits}f}"


def _walk_cell(walk: dict[str, Any]) -> str:
    if walk["completion_time_s"] is not None:
        return f"{walk['completion_time_s']:.1f}" + ("" if walk["held"] else " (left the tunnel)")
    if walk["held"]:
        return f"> {walk['sim_time_s']:.0f}, held (not completed)"
    return f"lost (max abs(l) {walk['max_abs_lateral_error_m']:.1f} m)"


def render_results(results: dict[str, Any]) -> str:
    """The results table beside the paper's numbers, as Markdown."""
    header = (
        "| run | plant | completed in [s] | paper | V <= T_d after transient | max abs(l) [m] | "
        "mean abs(l) [m] | brake energy [J] | brake active [s] | interventions | infeasible |"
    )
    lines = [
        "# The paper's experiments in friwalk-mj",
        "",
        header,
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for group, plant, suffix in (
        ("guided", "MuJoCo", ""),
        ("unguided", "MuJoCo", " (no guidance)"),
        ("ideal_guided", "unicycle", ""),
    ):
        for name, m in results[group].items():
            paper = PAPER_TIMES[name] if group != "unguided" else "-"
            lines.append(
                f"| {name}{suffix} | {plant} | {_fmt(m['completion_time_s'], 1)} | {paper} | "
                f"{_fmt(m['fraction_V_below_Td'])} | {_fmt(m['max_abs_lateral_error_m'])} | "
                f"{_fmt(m['mean_abs_lateral_error_m'])} | {_fmt(m['brake_energy_J'])} | "
                f"{_fmt(m['brake_active_fraction'] * m['sim_time_s'], 1)} | "
                f"{m['brake_interventions']} | {_fmt(m['infeasible_fraction'])} |"
            )
    lines += [
        "",
        "## Largest uncooperative push held (MuJoCo, guided)",
        "",
        f"Held: within the tunnel for the whole run of {_held_for(results['holding_limit'])} s.",
        "",
        "| desired speed [m/s] | largest push held [N m] | first push lost [N m] | slowest completed held walk [s] |",
        "| --- | --- | --- | --- |",
    ]
    for row in results["holding_limit"]:
        held_times = [
            t["completion_time_s"]
            for t in row["tried"]
            if t["held"] and t["completion_time_s"] is not None
        ]
        lines.append(
            f"| {row['speed_m_s']:.2f} | {_largest_held(row)} | "
            f"{_fmt(row['first_push_lost_Nm'], 3)} | "
            f"{_fmt(max(held_times), 1) if held_times else '-'} |"
        )
    lines += [
        "",
        "## Completion-time ratio T_d = 0.02 / T_d = 0.5 against the person's speed gain k5",
        "",
        "| k5 [1/s] | T_d = 0.5 [s] | T_d = 0.02 [s] | ratio (paper: 32/25 = 1.28) |",
        "| --- | --- | --- | --- |",
    ]
    for row in results["time_ratio"]:
        lines.append(
            f"| {row['k5']:.2f} | {_fmt(row['time_T_d_0.5_s'], 1)} | "
            f"{_fmt(row['time_T_d_0.02_s'], 1)} | {_fmt(row['ratio'], 3)} |"
        )
    cap = results["friction_capacity_Nm"]
    lines += [
        "",
        f"## Brake models: viscous (paper) against friction ({cap} N m per wheel), MuJoCo, guided",
        "",
        "| run | brake | completed in [s] | mean abs(l) after transient [m] | max abs(l) [m] | "
        "brake energy [J] | interventions |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for group, brake in (("guided", "viscous"), ("friction_guided", "friction")):
        for name, m in results[group].items():
            lines.append(
                f"| {name} | {brake} | {_fmt(m['completion_time_s'], 1)} | "
                f"{_fmt(m['mean_abs_lateral_error_after_transient_m'], 3)} | "
                f"{_fmt(m['max_abs_lateral_error_m'])} | {_fmt(m['brake_energy_J'])} | "
                f"{m['brake_interventions']} |"
            )
    held_for = _held_for([*results["holding_limit"], *results["friction_holding_limit"]])
    lines += [
        "",
        f"Held: within the tunnel for the whole run of {held_for} s.",
        "",
        "| desired speed [m/s] | largest push held, viscous [N m] | largest push held, friction [N m] |",
        "| --- | --- | --- |",
    ]
    for v_row, f_row in zip(
        results["holding_limit"], results["friction_holding_limit"], strict=True
    ):
        lines.append(
            f"| {v_row['speed_m_s']:.2f} | {_largest_held(v_row)} | {_largest_held(f_row)} |"
        )
    walk = results["walk_time_vs_push"]
    lines += [
        "",
        "Walk time of the uncooperative person against its push [s]:",
        "",
        "| push A [N m] | viscous | friction |",
        "| --- | --- | --- |",
    ]
    for push, t_v, t_f in zip(walk["pushes_Nm"], walk["viscous"], walk["friction"], strict=True):
        lines.append(f"| {push:.2f} | {_walk_cell(t_v)} | {_walk_cell(t_f)} |")
    lines.append("")
    return "\n".join(lines)


def _held_for(limits: Sequence[Mapping[str, Any]]) -> str:
    """How long the holding-limit runs lasted [s], as text (one value: every run is cut alike)."""
    return "/".join(sorted({f"{row['held_for_s']:.0f}" for row in limits}))
