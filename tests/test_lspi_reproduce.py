"""`slungload reproduce`: figures and claims.md from one run; bad --out is one line, exit 2."""

import pytest

from slungload.cli import main


def test_reproduce_refuses_an_out_path_that_is_a_file_in_one_line(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("")
    assert main(["reproduce", "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"slungload: error: --out {target} exists and is not a folder"]


@pytest.mark.slow
def test_reproduce_writes_four_figures_and_a_claims_table_with_a_verdict_per_row(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == ["fig4_line.png", "fig5_trials.png", "fig6_noise_cable.png", "fig7_sim_to_real.png"]
    text = (tmp_path / "claims.md").read_text()
    table = [line for line in text.split("## Per seed")[0].splitlines() if line.startswith("| ") and "---" not in line]
    rows = table[1:]  # after the header
    assert len(rows) == 13
    assert all(row.rstrip().endswith(("| holds |", "| does not hold |")) for row in rows)
    assert "Timing" in text and "Fig. 7" in text
