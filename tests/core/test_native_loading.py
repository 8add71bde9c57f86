"""Which loop runs: the installed compiled module when its stamp matches the running libraries,
else the Python loop after one warning line (core.native.loading); `simulate --json` says
which ran."""

from __future__ import annotations

import json
import subprocess
import sys

from core.native import loading
from services.cli import main as tcopt

TARGET = ("0.25", "-0.22", "0.60")


def test_the_installed_module_matches_the_running_libraries():
    module = loading.compiled_module()
    assert module is not None
    assert module.built_with() == loading.running_versions()


def test_simulate_json_says_the_compiled_loop_ran(capsys):
    assert tcopt(["simulate", "reaching", "--target", *TARGET, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["loop"] == "compiled"


def _two_rollouts(prelude: str) -> tuple[list[str], list[str]]:
    """(the loops of two reaching rollouts, stderr lines) in a fresh interpreter."""
    code = prelude + (
        "\nimport json\nfrom core.scenarios.reaching import Reaching\n"
        "s = Reaching((0.25, -0.22, 0.60))\ns.visual = False\n"
        "print(json.dumps([s.run(s.theta0).summary['loop'] for _ in range(2)]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True)  # fmt: skip
    return json.loads(done.stdout), done.stderr.splitlines()


def test_a_module_stamped_with_other_versions_falls_back_with_one_warning():
    loops, warning = _two_rollouts(
        "import core.native._rollout as m\n"
        "stamp = m.built_with()\n"
        "m.built_with = lambda: stamp | {'mujoco': 3002007, 'pinocchio': '3.4.0'}\n"
    )
    assert loops == ["python", "python"]
    assert len(warning) == 1, warning
    running = loading.running_versions()
    assert (f"built for pinocchio 3.4.0 (running {running['pinocchio']}), mujoco 3002007 "
            f"(running {running['mujoco']})") in warning[0]
    assert "Python loop" in warning[0] and "pip install" in warning[0]


def test_a_missing_module_falls_back_with_one_warning():
    loops, warning = _two_rollouts("import sys\nsys.modules['core.native._rollout'] = None\n")
    assert loops == ["python", "python"]
    assert len(warning) == 1, warning
    assert "the compiled rollout loop is not installed" in warning[0]
    assert "Python loop" in warning[0] and "pip install" in warning[0]
