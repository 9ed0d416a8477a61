"""The examples in examples/ run, and the LSPI agent driven through the Gymnasium
environment flies exactly the episode of the ``lspi`` controller."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")

from slungload.studies import load_scenario, run_episode

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _same_episode(got: dict, expected: dict) -> None:
    def kept(m):
        return {k: v for k, v in m.items() if "_us" not in k and k != "controller" and not k.startswith("lspi_")}
    assert kept(got) == kept(expected)


def test_the_random_policy_example_flies_a_whole_episode(capsys):
    namespace = runpy.run_path(str(EXAMPLES / "random_policy.py"))
    assert namespace["metrics"]["steps"] == load_scenario("line").steps and not namespace["metrics"]["diverged"]
    assert capsys.readouterr().out.startswith("random residuals: return -")


@pytest.mark.slow
def test_the_lspi_agent_through_the_env_flies_the_lspi_controllers_episode(capsys):
    namespace = runpy.run_path(str(EXAMPLES / "lspi_agent.py"))
    expected = run_episode(load_scenario("line", {"controller": {"kind": "lspi"}}), seed=namespace["SEED"]).metrics
    _same_episode(namespace["metrics"], expected)
    assert namespace["agent"].stats() == {k: v for k, v in expected.items() if k.startswith("lspi_")}
    assert "LSPI through the environment" in capsys.readouterr().out


def test_the_guides_environment_example_runs(capsys):
    page = EXAMPLES.parent / "docs" / "guide" / "rl.md"
    section = page.read_text().split("\n## The Gymnasium environment\n", 1)[1].split("\n## ", 1)[0]
    block = re.findall(r"^```python\n(.*?)^```", section, flags=re.S | re.M)[0]
    namespace: dict = {"__name__": "guide_example"}
    exec(compile(block, str(page), "exec"), namespace)
    assert namespace["info"]["metrics"]["steps"] == load_scenario("line").steps
    assert float(capsys.readouterr().out) > 0.0
