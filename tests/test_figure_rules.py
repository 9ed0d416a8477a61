"""The figure rules (docs/conventions.md "Figures") and the report's summary figure: no
panel for a constant metric or a counter, a log axis where values span more than a
decade, colour families per row kind, legends outside the data, at most 900 px wide, and
the summary figure first in report.md with its verdict table."""

from __future__ import annotations

import csv
import io
import struct
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from slungload.studies.figure_rules import (
    DPI,
    MAX_WIDTH_IN,
    is_counter,
    legend_outside,
    new_figure,
    row_styles,
    set_value_scale,
    spans_decades,
)
from slungload.studies.report import build_report
from slungload.studies.report_figures import metric_vs_axis_figure, panel_metrics
from slungload.studies.results_store import run_columns
from slungload.studies.study_results import ci95, load_results
from slungload.studies.summary_figure import FAILED_COLOUR, MARKS, column_order, study_row_styles, summary_figure

CABLES = ("0.5", "0.62", "0.75")


def write_study(folder: Path, rows: list[dict]) -> None:
    """A runs.csv of hand-made rows swept over ``plant.cable_length_m`` (nominal 0.62)."""
    columns = run_columns(("plant.cable_length_m",), "episode")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        full = {c: "" for c in columns}
        full.update({"oracle": "false", "learns": "false", "status": "ok", "slack_fraction": "0.0", "failure": "0",
                     "rms_swing_deg": "2.0", "swing_over_bound_s": "0.0", "swing_excess_max_deg": "0.0"})
        full.update({k: str(v) for k, v in row.items()})
        full["nominal"] = "true" if full["plant.cable_length_m"] == "0.62" else "false"
        full["run_key"] = f"{full['controller']}|cable={full['plant.cable_length_m']}|seed={full['seed_value']}"
        writer.writerow(full)
    (folder / "runs.csv").write_text(buffer.getvalue())


ROLES = {"lspi": {"learns": "true"}, "lspi.off": {"off_of": "lspi"}, "lqr-oracle": {"oracle": "true"}}
SCALE = {"pd": 30.0, "lqr": 1.0, "lspi": 0.5, "lspi.off": 30.0, "lqr-oracle": 0.2}


def mixed_study(folder: Path) -> None:
    """Errors from 0.2 mm to 30 mm (more than two decades), a constant rms swing, counters."""
    rows = []
    for controller, scale in SCALE.items():
        for k, cable in enumerate(CABLES):
            for seed in range(4):
                wobble = 1.0 + 0.03 * seed + 0.1 * float(cable)
                rows.append({"controller": controller, "seed_value": seed, "plant.cable_length_m": cable,
                             "rms_error_after_settle_m": 1e-3 * scale * wobble, "max_swing_deg": 2.0 * wobble,
                             "swing_over_bound_s": 0.02 * (seed + k), "failure": int(seed < k),
                             "extra": f'{{"lspi_solves": {100 + seed + k}, "updates": {seed * k}, "gain": {wobble}}}',
                             **ROLES.get(controller, {})})
    write_study(folder, rows)


def titles(fig: Figure) -> dict[str, object]:
    return {ax.get_title(): ax for ax in fig.axes if ax.get_title()}


def test_a_metric_constant_over_the_study_draws_no_panel(tmp_path):
    mixed_study(tmp_path)
    panels = titles(metric_vs_axis_figure(load_results(tmp_path), 0))
    assert "rms_error_after_settle_m" in panels and "max_swing_deg" in panels
    assert "rms_swing_deg" not in panels and "swing_excess_max_deg" not in panels


def test_counters_draw_no_panel_even_when_they_vary(tmp_path):
    mixed_study(tmp_path)
    results = load_results(tmp_path)
    panels = titles(metric_vs_axis_figure(results, 0))
    for counter in ("swing_over_bound_s", "failure", "lspi_solves", "updates"):
        assert len({results.interval("pd", c, counter).mean for c in results.conditions}) == 3  # it varies
        assert counter not in panels and counter not in panel_metrics(results)
    assert "gain" in panels  # a float statistic a controller reports is a measurement


def test_integer_statistics_are_counters_floats_and_booleans_are_not():
    assert is_counter("solver_failures") and is_counter("lspi_transitions") and is_counter("swing_over_bound_s")
    assert is_counter("anything", [0, 3, 12])
    assert not is_counter("anything", [0, 3.5]) and not is_counter("anything", [True, False])
    assert not is_counter("rms_error_after_settle_m")


def test_a_metric_spanning_more_than_a_decade_gets_a_log_axis(tmp_path):
    mixed_study(tmp_path)
    panels = titles(metric_vs_axis_figure(load_results(tmp_path), 0))
    assert panels["rms_error_after_settle_m"].get_yscale() == "log"
    assert panels["max_swing_deg"].get_yscale() == "linear"


def test_the_log_rule_needs_positive_values_spanning_more_than_ten_times_a_time_history_its_peak_over_its_median():
    assert spans_decades([0.001, 0.0101]) and not spans_decades([0.001, 0.01])
    assert not spans_decades([0.0, 0.001, 0.5]) and not spans_decades([-0.1, 0.001, 0.5])
    transient = [0.0, 0.1, *([0.002] * 50)]  # starts on the reference, one peak, then millimetres
    assert spans_decades(transient, time_history=True) and not spans_decades(transient)
    oscillation = np.abs(np.sin(np.linspace(0.01, 20.0, 1000)))  # dips through zero at instants
    assert spans_decades(oscillation) and not spans_decades(oscillation, time_history=True)
    assert spans_decades([np.nan, 0.001, 0.5])
    ax = new_figure(4, 3).add_subplot()
    assert set_value_scale(ax, [1.0, 200.0], "x") and ax.get_xscale() == "log" and ax.get_yscale() == "linear"


def test_each_row_kind_has_its_colour_family_and_off_rows_are_dashed_in_their_learners_colour():
    rows = [("pd", "baseline"), ("lqr", "baseline"), ("lspi", "learner"), ("lspi.off", "off"),
            ("lspi-z", "learner"), ("lspi-z.off", "off"), ("lqr-oracle", "oracle")]
    styles = row_styles(rows, {"lspi.off": "lspi", "lspi-z.off": "lspi-z"})

    def hue(label: str) -> str:
        r, g, b = (int(to_hex(styles[label].colour)[i:i + 2], 16) for i in (1, 3, 5))
        return "grey" if max(r, g, b) - min(r, g, b) < 20 else ("warm" if r > b else "cool")

    assert [hue(c) for c, _ in rows] == ["cool", "cool", "warm", "warm", "warm", "warm", "grey"]
    assert styles["pd"].colour != styles["lqr"].colour and styles["lspi"].colour != styles["lspi-z"].colour
    assert styles["lspi.off"].colour == styles["lspi"].colour and styles["lspi-z.off"].colour == styles["lspi-z"].colour
    assert {styles[c].linestyle for c in ("pd", "lqr", "lspi", "lspi-z")} == {"-"}
    assert styles["lspi.off"].linestyle == styles["lspi-z.off"].linestyle == "--"
    assert styles["lqr-oracle"].linestyle not in ("-", "--")


def test_a_studys_lines_follow_their_controllers_roles(tmp_path):
    mixed_study(tmp_path)
    results = load_results(tmp_path)
    assert column_order(results) == ["pd", "lqr", "lspi", "lspi.off", "lqr-oracle"]
    assert [results.role(c) for c in column_order(results)] == ["baseline", "baseline", "learner", "off", "oracle"]
    styles = study_row_styles(results)
    panel = titles(metric_vs_axis_figure(results, 0))["rms_error_after_settle_m"]
    lines = {to_hex(line.get_color()): line.get_linestyle() for line in panel.get_lines()}
    assert lines[to_hex(styles["lspi"].colour)] in ("-", "--")  # the learner and its .off share a colour
    assert lines[to_hex(styles["lqr-oracle"].colour)] == "-."


def overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_legends_cover_no_axes(tmp_path):
    mixed_study(tmp_path)
    fig = metric_vs_axis_figure(load_results(tmp_path), 0)
    single = new_figure(6, 3)
    ax = single.add_subplot()
    ax.plot([0, 1], [0, 1], label="a")
    legend_outside(ax)
    for figure in (fig, single):
        canvas = FigureCanvasAgg(figure)
        canvas.draw()
        renderer = canvas.get_renderer()
        legends = figure.legends + [a.get_legend() for a in figure.axes if a.get_legend() is not None]
        assert legends
        for legend in legends:
            box = legend.get_window_extent(renderer)
            assert not any(overlaps(box, a.get_window_extent(renderer)) for a in figure.axes)


def png_size(path: Path) -> tuple[int, int]:
    width, height = struct.unpack(">II", path.read_bytes()[16:24])
    return width, height


def test_the_summary_figure_opens_the_report_and_every_figure_fits_900_px(tmp_path):
    mixed_study(tmp_path)
    text = build_report(tmp_path).read_text()
    first_image = text.index("![")
    assert text[first_image:].startswith("![summary](figures/summary.png)")
    assert first_image < text.index("## Setup") < text.index("## Advantage over the best baseline")
    assert text.count("figures/summary.png") == 1
    pngs = sorted((tmp_path / "figures").glob("*.png"))
    assert {p.name for p in pngs} >= {"summary.png", "metrics_vs_plant_cable_length_m.png"}
    for png in pngs:
        assert png_size(png)[0] <= MAX_WIDTH_IN * DPI


def test_the_verdict_table_names_the_best_baseline_and_each_learners_verdict_with_its_interval(tmp_path):
    mixed_study(tmp_path)
    results = load_results(tmp_path)
    text = build_report(tmp_path, figures=False).read_text()
    summary = text.split("## Summary")[1].split("## Setup")[0]
    assert "- lspi against the best baseline: better in 3 of 3 conditions." in summary
    condition = (("plant.cable_length_m", "0.75"),)
    lspi = [float(r["rms_error_after_settle_m"]) for r in results.cell("lspi", condition)]
    lqr = [float(r["rms_error_after_settle_m"]) for r in results.cell("lqr", condition)]
    ratio = ci95(a / b for a, b in zip(lspi, lqr, strict=True))
    row = next(line for line in summary.splitlines() if line.startswith("| cable_length_m = 0.75 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "lqr"
    assert cells[2] == results.interval("lqr", condition, "rms_error_after_settle_m").text(1000.0)
    assert cells[3] == f"better {ratio.mean:.3f} [{ratio.lo:.3f}, {ratio.hi:.3f}]"


def test_summary_cells_carry_the_ratio_the_verdict_marks_and_failed_runs_drawn_apart(tmp_path):
    mixed_study(tmp_path)
    rows = list(csv.DictReader((tmp_path / "runs.csv").open()))
    for row in rows:
        if row["controller"] == "pd" and row["plant.cable_length_m"] == "0.5" and row["seed_value"] == "1":
            row.update(status="diverged", rms_error_after_settle_m="")
    with (tmp_path / "runs.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    results = load_results(tmp_path)
    fig = summary_figure(results)
    ax = fig.axes[0]
    columns = column_order(results)
    image = ax.get_images()[0].get_array()
    assert np.ma.is_masked(image[0, columns.index("pd")])  # the diverged cell has no ratio
    failed = [p for p in ax.patches if isinstance(p, Rectangle) and to_hex(p.get_facecolor()) == FAILED_COLOUR]
    assert [(p.get_x() + 0.5, p.get_y() + 0.5) for p in failed] == [(columns.index("pd"), 0)]
    marks = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text() for t in ax.texts}
    assert marks[(0, columns.index("pd"))] == "✕"
    assert marks[(1, columns.index("lqr"))] == MARKS["best"]
    lspi, pd = image[1, columns.index("lspi")], image[1, columns.index("pd")]
    assert lspi == pytest.approx(0.5, rel=0.05) and pd == pytest.approx(30.0, rel=0.05)
    assert marks[(1, columns.index("lspi"))] == f"{lspi:.3g} {MARKS['better']}"
    assert marks[(1, columns.index("pd"))] == f"{pd:.3g} {MARKS['worse']}"
    (best,) = ax.child_axes
    assert [t.get_text() for t in best.get_yticklabels()] == ["best: lqr"] * 3


def test_a_study_without_a_baseline_has_no_summary_figure(tmp_path):
    write_study(tmp_path, [{"controller": "lspi", "seed_value": s, "plant.cable_length_m": "0.62",
                            "rms_error_after_settle_m": 1.0 + 0.1 * s, "learns": "true"} for s in range(3)])
    assert summary_figure(load_results(tmp_path)) is None
    assert "## Summary" not in build_report(tmp_path).read_text()


def synthetic_trace(scale: float) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 10.0, 501)
    trace = {"t": t, "err": scale * np.concatenate([[0.0], np.exp(-t[1:]) + 1e-3])}
    for i, axis in enumerate("xyz"):
        trace[f"ref_{axis}"] = np.sin(t + i)
        trace[f"load_{axis}"] = np.sin(t + i) + scale * 0.01
        trace[f"quad_{axis}"] = np.sin(t + i) + scale * 0.02
    for axis in "xy":
        trace[f"swing_{axis}"] = 0.01 * np.cos(t)
        trace[f"est_swing_{axis}"] = 0.011 * np.cos(t)
    return trace


def test_the_episode_and_reproduce_figures_fit_900_px(tmp_path):
    from slungload.studies.figures import plot_error_swing, plot_path
    from slungload.studies.reproduce.figures import (
        flight_figure,
        noise_cable_figure,
        sim_to_real_figure,
        trials_figure,
    )

    a, b = synthetic_trace(1.0), synthetic_trace(2.0)
    plot_path(a, tmp_path / "path.png")
    plot_error_swing(a, tmp_path / "error.png")
    flight_figure(a, b, "flight", 2.0, tmp_path / "flight.png")
    trials_figure([a, b], [b, a], [0, 1], "trials", 2.0, tmp_path / "trials.png")
    noise_cable_figure(a, b, 5.0, "cable", tmp_path / "cable.png")
    sim_to_real_figure(a, b, b, a, "sim to real", tmp_path / "s2r.png")
    sizes = {p.name: png_size(p) for p in tmp_path.glob("*.png")}
    assert len(sizes) == 6
    assert all(width <= MAX_WIDTH_IN * DPI for width, _ in sizes.values())


def test_a_time_historys_log_axis_shows_three_decades_below_its_peak_and_a_signed_one_stays_linear():
    ax = new_figure(4, 3).add_subplot()
    t = np.linspace(0.0, 10.0, 1001)
    error = np.concatenate([[0.0, 1e-7], 0.1 * np.exp(-t[2:]) + 1e-3])
    assert set_value_scale(ax, error, time_history=True) and ax.get_yscale() == "log"
    peak = float(error.max())
    assert ax.get_ylim() == pytest.approx((1.5e-3 * peak, 1.5 * peak))  # the 1e-7 dip leaves the axis
    signed = new_figure(4, 3).add_subplot()
    assert not set_value_scale(signed, np.concatenate([error, [-1e-3]]), time_history=True)
    assert signed.get_yscale() == "linear"
