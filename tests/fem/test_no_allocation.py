"""The per-step path of the FEM core allocates no heap memory (docs/development.md,
"Conventions"): counted with a malloc shim preloaded into a child interpreter."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SHIM = r"""
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
static long count = 0;
static void* (*real_malloc)(size_t) = 0;
void* malloc(size_t n) {
  if (!real_malloc) real_malloc = (void* (*)(size_t))dlsym(RTLD_NEXT, "malloc");
  __atomic_add_fetch(&count, 1, __ATOMIC_RELAXED);
  return real_malloc(n);
}
long shim_count(void) { return count; }
"""

CHILD = textwrap.dedent(
    """
    import ctypes, json, numpy as np, softservo
    count = ctypes.CDLL(None).shim_count
    count.restype = ctypes.c_long
    robot = softservo.load_scene("diamond")
    ws = robot.workspace
    ws.factor_policy = "reuse"
    ws.reuse_contraction = 0.999  # keep the factor: count the iterations, not CHOLMOD
    def command(k):
        t = 2 * np.pi * k / 40
        return 1e-3 * np.array([3 + np.cos(t), 3 + np.sin(t), 3 - np.cos(t), 3 - np.sin(t)])
    commands = [command(k) for k in range(80)]
    for k in range(10):
        ws.set_cable_displacement(commands[k])
    # What a call costs in the bindings alone (argument and result conversion).
    c0 = count()
    for _ in range(20):
        ws.set_cable_displacement(commands[9])
    baseline = (count() - c0) / 20
    extra, iterations = [], 0
    for k in range(10, 60):
        c0 = count()
        stats = ws.set_cable_displacement(commands[k])
        used = count() - c0
        if stats.factorizations == 0:
            extra.append(used - baseline)
            iterations += stats.iterations
    print(json.dumps({"baseline": baseline, "extra": extra, "iterations": iterations}))
    """
)


@pytest.mark.slow
def test_equilibrium_steps_allocate_nothing(tmp_path: Path):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build the malloc shim")
    (tmp_path / "shim.c").write_text(SHIM)
    shim = tmp_path / "shim.so"
    subprocess.run(
        [cc, "-shared", "-fPIC", "-O2", "-o", shim, tmp_path / "shim.c", "-ldl"], check=True
    )
    env = dict(os.environ, LD_PRELOAD=str(shim))
    out = subprocess.run(
        [sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True
    )
    import json

    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["iterations"] > 2 * len(result["extra"])  # several Newton iterations per step
    assert len(result["extra"]) >= 20
    # Every step costs exactly what the bindings cost: the core itself allocates nothing.
    assert max(result["extra"]) <= 0, result
