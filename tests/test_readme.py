"""The README is a front page: short, its commands real, its links alive. Its Python example
runs in tests/test_episode.py; the code of the user guide's pages runs in the tests of what
each page describes (test_episode, test_conformance, test_interop, test_examples)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from slungload.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_readme_is_at_most_200_lines():
    assert len(README.splitlines()) <= 200


def _shell_commands() -> list[str]:
    blocks = re.findall(r"^```sh\n(.*?)^```", README, flags=re.S | re.M)
    return [line.split("#", 1)[0].strip() for block in blocks for line in block.splitlines() if line.strip()]


def test_the_readmes_two_commands_are_make_targets_that_ci_runs_or_a_tested_command_backs():
    assert _shell_commands() == ["make demo", "make test"]
    makefile = (ROOT / "Makefile").read_text()
    # `make test` is CI's (.ci/run); `make demo` runs `slungload demo`, whose study is the headline's
    # first seeds (tests/test_study_catalog.py) and whose refusals are tested (tests/test_study_cli.py).
    assert re.search(r"^test: .*\n\t.*pytest", makefile, flags=re.M)
    assert re.search(r"^demo: .*\n\t\$\(BIN\)/slungload demo\b", makefile, flags=re.M)
    assert "make test\n" in (ROOT / ".ci" / "run").read_text()


def test_the_subcommands_the_readme_lists_are_the_clis(capsys):
    listed = re.search(r"^- `slungload` command: (.*?);\s+see `slungload --help`", README, flags=re.S | re.M)
    assert listed is not None
    named = re.findall(r"`(\w+)`", listed.group(1))
    with pytest.raises(SystemExit) as exited:
        main(["--help"])
    assert exited.value.code == 0
    choices = re.search(r"\{([a-z,]+)\}", capsys.readouterr().out)
    assert choices is not None and sorted(named) == sorted(choices.group(1).split(","))


def test_every_file_the_readme_links_to_exists():
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README)
    assert any(t.startswith("docs/guide/") for t in targets) and any(t.startswith("docs/findings/") for t in targets)
    missing = [t for t in targets if not (ROOT / t).is_file()]
    assert not missing, f"the README links to files that do not exist: {missing}"
