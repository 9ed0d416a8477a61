"""The columns of an episode's trace (``trace.csv``; docs/conventions.md "Episode output
folder"): what `slungload.closed_loop.simulate` records per control step, and what the
result files of the studies layer read back. A leaf module, so that reading result files
does not import the closed loop."""

from __future__ import annotations

__all__ = ["CABLE_COLUMNS", "IDENTIFICATION_COLUMNS", "MAX_TRACE_BYTES", "TRACE_COLUMNS", "check_in_memory",
           "in_memory_trace_bytes", "trace_columns"]

TRACE_COLUMNS = (
    "t", "ref_x", "ref_y", "ref_z", "load_x", "load_y", "load_z", "quad_x", "quad_y", "quad_z",
    "swing_x", "swing_y", "est_swing_x", "est_swing_y", "cmd_x", "cmd_y", "cmd_z", "err",
)
"""Columns of ``trace.csv``: SI, angles in rad; ``err = |p_ref - p_L|`` (m)."""

IDENTIFICATION_COLUMNS = ("est_cable_length_m", "est_cable_length_var_m2", "est_load_mass_kg", "est_load_mass_var_kg2")
"""Columns that follow `TRACE_COLUMNS` when the estimator identifies the model
(`slungload.estimate.IdentifiedModel`: the figures and their variances, m, m^2, kg, kg^2;
NaN where a step's estimate carries none)."""

CABLE_COLUMNS = ("cable_stretch_m", "cable_tension_N")
"""Columns that follow (after `IDENTIFICATION_COLUMNS`, when there) on a plant with the elastic
cable: its stretch ``|x_L - x_Q| - L`` (m) and tension (N, 0 while slack) at the row's time."""


def trace_columns(identifies: bool, elastic_cable: bool = False) -> tuple[str, ...]:
    """The columns of a trace.

    Parameters
    ----------
    identifies : bool
        Whether the estimator identifies anything (a non-empty `Estimator.identifies`).
    elastic_cable : bool
        Whether the plant's cable is the elastic one (`slungload.plant.Plant.elastic_cable`).

    Returns
    -------
    tuple of str
        `TRACE_COLUMNS`, then `IDENTIFICATION_COLUMNS` when `identifies`, then `CABLE_COLUMNS`
        when `elastic_cable`: a trace of an estimator that identifies nothing, on the rigid
        cable, keeps the columns it always had.
    """
    return (TRACE_COLUMNS + (IDENTIFICATION_COLUMNS if identifies else ())
            + (CABLE_COLUMNS if elastic_cable else ()))


MAX_TRACE_BYTES = 2**28
"""The largest trace (256 MiB) a flight keeps in memory (`in_memory_trace_bytes`): 1.5
million control steps of `TRACE_COLUMNS`, 8.5 h at the default 50 Hz. A longer flight streams
its trace to disk (``trace_sink`` of `slungload.closed_loop.simulate`,
`slungload.trace_stream.TraceWriter`; ``slungload run --stream``)."""


def in_memory_trace_bytes(steps: int, columns: int) -> int:
    """The bytes of a trace held in memory: the columns and the (2, 2) swing covariance per step.

    Parameters
    ----------
    steps : int
        Control steps.
    columns : int
        Columns of the trace (`trace_columns`).

    Returns
    -------
    int
        ``8 steps (columns + 4)``: float64 (the flight's working arrays come on top, a few
        times as much).
    """
    return 8 * steps * (columns + 4)


def check_in_memory(steps: int, columns: int, duration_s: float) -> None:
    """Refuse a flight whose in-memory trace would exceed `MAX_TRACE_BYTES`.

    Parameters
    ----------
    steps : int
        Control steps of the flight.
    columns : int
        Columns of its trace.
    duration_s : float
        Its flight time (s), for the message.

    Raises
    ------
    ValueError
        One line naming the size and how to stream the trace instead.
    """
    size = in_memory_trace_bytes(steps, columns)
    if size > MAX_TRACE_BYTES:
        raise ValueError(f"duration_s = {duration_s:g} s is {steps:,} control steps: its trace would take "
                         f"{size / 2**30:.3g} GiB in memory, over the {MAX_TRACE_BYTES // 2**20} MiB limit; stream "
                         "it to disk instead (slungload run --stream, or simulate(..., "
                         "trace_sink=slungload.trace_stream.TraceWriter(path)))")
