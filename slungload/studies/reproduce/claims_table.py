"""``claims.md``: the protocol (seeds, noise, what tuned what), one row per claim, per-seed numbers."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from slungload.studies.reproduce.protocol import (
    HELD_OUT_SCENARIOS,
    LEARNING_SEED_BASE,
    LIGHT_NOISE,
    TUNING_SCENARIOS,
    TUNING_STUDY,
)
from slungload.studies.study import load_study

if TYPE_CHECKING:
    from slungload.studies.reproduce.pipeline import Reproduction

__all__ = ["TITLE", "write_claims"]

TITLE = ("# Palunko, Faust, Cruz, Tapia and Fierro, \"A reinforcement learning approach towards autonomous "
         "suspended load manipulation using aerial robots\" (ICRA 2013): simulation results reproduced")


def _tuning_text() -> str:
    study = load_study(TUNING_STUDY)
    seeds = study.seeds
    labels = ", ".join(c.label for c in study.controllers)
    return (f"Tuning: the tracker options of the paper scenarios are chosen with the catalog study "
            f"`{TUNING_STUDY}` (`slungload study {TUNING_STUDY}`): base scenario `{study.base.get('name', '?')}` "
            f"(tuning scenarios: {', '.join(TUNING_SCENARIOS)}), seed values {seeds[0]}-{seeds[-1]}, variants "
            f"{labels}. No claim below is judged on those seeds; {', '.join(HELD_OUT_SCENARIOS)} was never "
            "tuned on.")


def _protocol_lines(rep: Reproduction) -> list[str]:
    o = rep.options
    seeds = o.judged_seeds
    noise = (f"quad and load position {LIGHT_NOISE.quad_position_std_m * 1000:.0f} mm, swing angle "
             f"{LIGHT_NOISE.swing_angle_std_rad} rad")
    lines = [
        "Control at 0.05 s (20 Hz; the paper does not state its step, its 800 steps and its marks at 15 s and "
        "20 s imply it). Every number below comes from running `slungload reproduce` on this machine.", "",
        f"Judging: seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} trials per row, 95 % Student-t intervals as "
        "`mean [low, high]`), every learner row beside its base with learning off on the same scenario, seeds "
        f"and noise. Light sensor noise ({noise}) was added to the scenarios that have none: "
        f"{', '.join(rep.noise_added) or 'none'}. Frozen replays learn first on seeds "
        f"{LEARNING_SEED_BASE} + 10 seed + k.", "",
        _tuning_text(), "",
        f"Ran {rep.flights} flights in {rep.wall_s:.0f} s with {o.workers} worker(s).",
    ]
    if o.reduced:
        lines += ["", f"**Reduced run** ({len(seeds)} seeds, {o.learning_episodes} learning episode(s), "
                  f"{o.duration_s or 40:.0f} s flights, {o.timing_steps} timed steps): a check of the protocol, "
                  "not the paper's claims."]
    return lines


def _per_seed_lines(name: str, protocol: str, rows: list[dict[str, Any]]) -> list[str]:
    def mm(value: Any) -> str:
        return "diverged" if value is None else f"{value * 1000:.1f}"

    lines = ["", f"### {name}, {protocol}", "",
             "| seed | learner rms error after 15 s (mm) | base (mm) | learner max error after 15 s (mm) | "
             "base (mm) | learner rms swing (deg) | base (deg) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {mm(r['learner_rms_error_after_settle_m'])} | "
                     f"{mm(r['base_rms_error_after_settle_m'])} | {mm(r['learner_max_error_after_settle_m'])} | "
                     f"{mm(r['base_max_error_after_settle_m'])} | {r['learner_rms_swing_deg']:.3f} | "
                     f"{r['base_rms_swing_deg']:.3f} |")
    return lines


def write_claims(rep: Reproduction, path: Path) -> None:
    """Write ``claims.md`` of a reproduction.

    Parameters
    ----------
    rep : Reproduction
        The judged claims and their numbers.
    path : pathlib.Path
        The file to write.
    """
    lines = [TITLE, "", *_protocol_lines(rep), "", "## Claims", "",
             "| claim | paper | judged on | learner | base (learning off) | verdict |", "|---|---|---|---|---|---|"]
    for c in rep.claims:
        cells = (c.claim, c.paper, c.where, c.learner, c.base, c.verdict)
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    lines += ["", "## Per seed", ""]
    for name in (*TUNING_SCENARIOS, *HELD_OUT_SCENARIOS):
        numbers = rep.numbers.get(name, {})
        for protocol, label in (("online", "online: one flight learning from scratch"),
                                ("frozen", f"frozen after {rep.options.learning_episodes} learning episodes")):
            if protocol in numbers:
                lines += _per_seed_lines(name, label, numbers[protocol])
    path.write_text("\n".join(lines) + "\n")
