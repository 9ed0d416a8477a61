"""The columns of an episode's trace (``trace.csv``; docs/conventions.md "Episode output
folder"): what `slungload.closed_loop.simulate` records per control step, and what the
result files of the studies layer read back. A leaf module, so that reading result files
does not import the closed loop."""

from __future__ import annotations

__all__ = ["TRACE_COLUMNS"]

TRACE_COLUMNS = (
    "t", "ref_x", "ref_y", "ref_z", "load_x", "load_y", "load_z", "quad_x", "quad_y", "quad_z",
    "swing_x", "swing_y", "est_swing_x", "est_swing_y", "cmd_x", "cmd_y", "cmd_z", "err",
)
"""Columns of ``trace.csv``: SI, angles in rad; ``err = |p_ref - p_L|`` (m)."""
