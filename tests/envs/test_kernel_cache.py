"""The kernels' disk cache survives the simulator being imported under a second module name."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# attacker_observations calls kernels of another module (controllers): a cache entry written
# under one package name refers to them by that name.
PLAY = """
import numpy as np
from {package}.observations import attacker_observations
zeros = np.zeros((1, 2))
print(attacker_observations(zeros, zeros + 1.0, zeros, np.ones(1), np.zeros(1), np.zeros(1)).shape)
"""


def _play(package: str, cwd: Path, cache: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", PLAY.format(package=package)], cwd=cwd,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow  # starts a process
def test_importing_envs_from_the_repository_root_does_not_break_the_installed_package(tmp_path):
    cache = tmp_path / "numba-cache"
    first = _play("envs", REPO, cache)  # `import envs...` from the repository root
    assert first.returncode == 0, first.stderr
    for _ in range(2):  # compiled and cached, then loaded from the cache
        installed = _play("arboids.envs", tmp_path, cache)
        assert installed.returncode == 0, installed.stderr
    assert any(cache.rglob("*.nbi")), "the installed package should cache its kernels"
