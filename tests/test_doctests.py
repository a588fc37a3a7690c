"""Every module's Examples run as doctests, in both packages, and need no matplotlib to import.

Modules are found by walking the installed packages, not from a hand-written list, so a
new module's examples run without anyone remembering to add it.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
import subprocess
import sys

import pytest

import camera_tracking
import softservo


def _modules(package) -> list[str]:
    names = [package.__name__]
    names += [m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
    return sorted(n for n in names if not n.rpartition(".")[2].startswith("_fem"))


MODULES = _modules(softservo) + _modules(camera_tracking)


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_every_module_is_collected():
    # The examples the hand-written lists used to miss are among those that run.
    for name in (
        "softservo",
        "softservo.robot",
        "softservo.plant.simulated",
        "softservo.control.loop",
        "softservo.experiments.sweep",
        "softservo.plots.common",
        "camera_tracking.cli_common",
    ):
        assert name in MODULES
        assert doctest.testmod(importlib.import_module(name)).attempted > 0, name


@pytest.mark.parametrize(
    "package", ["softservo", "softservo.control", "softservo.plant", "softservo.experiments"]
)
def test_importing_does_not_load_matplotlib(package):
    code = f"import sys, {package}; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_the_figures_do_load_matplotlib():
    # The subprocess check above can fail: the figures need matplotlib.
    code = "import sys, softservo.plots; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
