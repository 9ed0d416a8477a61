"""The examples in examples/ run, each is a page of the docs' gallery, and the LSPI agent
driven through the Gymnasium environment flies exactly the episode of the ``lspi``
controller. (`make docs` runs every example; the ones below also run here.)"""

from __future__ import annotations

import ast
import re
import runpy
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")

from slungload.controllers import CONTROLLERS
from slungload.studies import load_scenario, run_episode

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _same_episode(got: dict, expected: dict) -> None:
    def kept(m):
        return {k: v for k, v in m.items() if "_us" not in k and k != "controller" and not k.startswith("lspi_")}
    assert kept(got) == kept(expected)


def _gallery_order() -> tuple[str, ...]:
    source = (EXAMPLES.parent / "docs" / "gallery_support.py").read_text()
    (node,) = [n for n in ast.parse(source).body
               if isinstance(n, ast.Assign) and [t.id for t in n.targets if isinstance(t, ast.Name)] == ["ORDER"]]
    return ast.literal_eval(node.value)


def test_every_example_is_a_gallery_page_with_a_title_in_the_gallerys_order():
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert sorted(_gallery_order()) == scripts
    for name in scripts:
        docstring = ast.get_docstring(ast.parse((EXAMPLES / name).read_text()), clean=False)
        assert docstring is not None, f"examples/{name} has no module docstring (the gallery page's title)"
        title, underline = docstring.strip("\n").split("\n")[:2]
        assert underline == "=" * len(title), f"examples/{name}: the docstring must open with a title underlined by ="


def test_the_random_policy_example_flies_a_whole_episode_and_renders_a_frame(capsys):
    namespace = runpy.run_path(str(EXAMPLES / "random_policy.py"))
    assert namespace["metrics"]["steps"] == load_scenario("line").steps and not namespace["metrics"]["diverged"]
    assert capsys.readouterr().out.startswith("random residuals: return -")
    frame = namespace["frame"]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == "uint8" and frame.std() > 0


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


def test_the_scenario_example_flies_pd_and_lqr_and_draws_the_error_on_a_log_axis():
    namespace = runpy.run_path(str(EXAMPLES / "run_a_scenario.py"))
    flights = namespace["flights"]
    assert set(flights) == {"pd", "lqr"}
    assert all(r.scenario.trajectory["kind"] == "figure8" and not r.metrics["diverged"] for r in flights.values())
    assert namespace["error_ax"].get_yscale() == "log"


def test_the_own_controller_example_passes_the_checks_and_the_broken_one_is_caught(capsys):
    # The example registers hold-above (replace=True) over this stand-in, as a reader's
    # script would; leaving the block removes it, so later tests find the shipped kinds.
    with CONTROLLERS.registered("hold-above", CONTROLLERS.factory("pd")):
        namespace = runpy.run_path(str(EXAMPLES / "own_controller.py"))
    out = capsys.readouterr().out
    assert "hold-above keeps the contract" in out
    assert "with gravity: vertical command at rest in hover is 9.81 m/s^2" in out
    assert "[controller] kp must be positive, got -1.0" in out
    assert [r.scenario.controller_kind for r in namespace["flights"].values()] == ["hold-above"] * 3


def test_the_python_control_example_closes_a_stable_loop_that_reaches_the_step():
    namespace = runpy.run_path(str(EXAMPLES / "python_control_loop.py"))
    assert abs(namespace["poles"]).max() < 1.0
    load_x = namespace["response"].outputs[0]
    assert abs(load_x[-1] - 0.5) < 1e-3
