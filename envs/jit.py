"""numba's `njit` for the simulator's kernels, with an on-disk cache tied to one import name.

numba keys its cache by source file, but a cached kernel that calls another kernel refers to it
by module name. The same files imported under a second name (`import envs.core` from the
repository root, beside the installed `arboids.envs`) would write entries that a process using
the other name then fails to load (ModuleNotFoundError: No module named 'envs'). So only the
installed name reads and writes the cache; under any other name the kernels compile in memory:
the same code, only slower to start.
"""

from __future__ import annotations

from numba import njit

CACHED_PACKAGE = "arboids.envs"


def kernel(function):
    """Compile `function` with numba, cached on disk only under the installed package name."""
    return njit(cache=function.__module__.startswith(f"{CACHED_PACKAGE}."))(function)
