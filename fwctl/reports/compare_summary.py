"""The comparison report's summary in words and figures: the verdicts' colours, the trade-off sentence, the radar
chart (the numbers are :mod:`fwctl.studies.ranking`'s)."""

from __future__ import annotations

from pathlib import Path

from fwctl.plotting.compare import plot_radar
from fwctl.plotting.figure import save_figure
from fwctl.studies.ranking import CRITERIA, dominant, radar_scores

__all__ = ["VERDICT_COLOURS", "tradeoff_sentence", "write_radar"]

#: Background colour of each verdict in the HTML report.
VERDICT_COLOURS = {
    "settled": "#b7e1b0",
    "not settled": "#f6e58d",
    "limit cycle": "#f5b36b",
    "chattering": "#f5b36b",
    "lightly damped": "#f6d08d",
    "saturated": "#c9b3e6",
    "diverged": "#f08080",
    "error": "#f08080",
}


def tradeoff_sentence(table: dict[str, dict[str, float]], ranks: dict[str, list[list[str]]]) -> str:
    """One sentence: the winner if one dominates, else who leads on which criteria."""
    ctrls = list(next(iter(table.values()), {}))
    if len(ctrls) == 1:
        return f"One controller was flown ({ctrls[0]}): the tables give its figures; there is none to rank it against."
    win = dominant(table)
    if win is not None:
        return f"**{win}** is at least as good as every other controller on every criterion: it is the winner."
    lead: dict[str, list[str]] = {}
    for c in CRITERIA:
        best = ranks[c.key][0]
        if len(best) == len(table[c.key]):
            continue  # all tied
        for ctrl in best:
            lead.setdefault(ctrl, []).append(c.short)
    parts = [f"{ctrl} leads on {', '.join(v)}" for ctrl, v in sorted(lead.items(), key=lambda kv: -len(kv[1]))]
    return "No controller is best on every criterion (no winner): " + "; ".join(parts) + "."


def write_radar(table: dict[str, dict[str, float]], ac: str, path: str | Path) -> Path:
    """Write the radar chart of :func:`radar_scores` (:func:`fwctl.plotting.compare.plot_radar`) to ``path``."""
    title = f"{ac}: best / value per criterion (outer = better)"
    fig = plot_radar(radar_scores(table), [c.short for c in CRITERIA], title)
    return save_figure(fig, path)
