"""The findings pages' numbers are stamped with commands that exist: every study file and
script a page names is shipped under docs/findings/, every shipped one is named by a page,
and every study file loads (so `slungload study docs/findings/studies/NAME.toml` runs)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from slungload.studies.study import load_study

FINDINGS = Path(__file__).resolve().parents[1] / "docs" / "findings"
PAGES = "\n".join(page.read_text() for page in sorted(FINDINGS.glob("*.md")))
STUDIES = sorted((FINDINGS / "studies").glob("*.toml"))
SCRIPTS = sorted(FINDINGS.glob("*.py"))
# Loading builds every controller of every condition; the nonlinear MPC's takes seconds.
SLOW_TO_BUILD = {"mpc-soft-swing"}


def test_every_study_file_and_script_a_findings_page_names_is_shipped():
    named = set(re.findall(r"docs/findings/((?:studies/)?[\w.-]+\.(?:toml|py))", PAGES))
    named -= {"NAME.py", "studies/NAME.toml"}   # the pattern the pages give the commands in
    assert named, "no findings page names a study file or script"
    missing = sorted(name for name in named if not (FINDINGS / name).is_file())
    assert not missing, f"findings pages name files that do not exist: {missing}"


def test_every_shipped_study_file_and_script_is_named_by_a_findings_page():
    unnamed = [path.name for path in STUDIES if f"studies/{path.stem}" not in PAGES and path.stem not in PAGES]
    unnamed += [path.name for path in SCRIPTS if f"docs/findings/{path.name}" not in PAGES]
    assert not unnamed, f"shipped but no findings page says what they measured: {unnamed}"


@pytest.mark.parametrize("path", [pytest.param(path, marks=[pytest.mark.slow] if path.stem in SLOW_TO_BUILD else [])
                                  for path in STUDIES], ids=[path.stem for path in STUDIES])
def test_every_findings_study_file_loads(path):
    study = load_study(path)
    assert study.name == path.stem
