"""Where numba keeps hydroarm's compiled kernels: one folder per version of the kernels' source.

numba's on-disk cache (``@njit(cache=True)``) is invalidated when the file of a cached function
changes, but not when a function it calls from *another* file does (numba's "Notes on Caching",
Cache limitations: "Cache invalidation fails to recognize changes in symbols defined in a
different file"). hydroarm's kernels call across files (the plant's RK4 calls the rigid-body and
actuator kernels, the controllers' fused step calls the fuzzy, observer and law kernels), so
after an edit of, say, ``hydroarm/sim/_rigid.py`` the RK4 step would silently keep the old
dynamics from the cache. :func:`configure` therefore points numba's cache at
``<user cache>/hydroarm/numba/<digest>``, the digest being that of every file in
:data:`KERNEL_FILES` and :data:`CONSTANT_FILES`: any edit to any kernel gives a fresh folder, and
nothing stale is reused (tests/test_jit_cache.py checks that the list holds every module that
compiles with numba). The component modules of ``hydroarm.actuators`` hold the compiled scalar
laws (Eq. 3–13) the kernels inline, so they are kernel files too; :data:`CONSTANT_FILES` are
modules that compile nothing but whose values the kernels freeze in as constants (the array
layouts of :mod:`hydroarm._layout`, the record rows of :mod:`hydroarm.control.interface`).

A ``NUMBA_CACHE_DIR`` set by the user wins. The folder also keeps compiled code out of the
source tree and works for a read-only install.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["KERNEL_FILES", "cache_dir", "configure"]

#: The modules that compile with numba.
KERNEL_FILES: tuple[str, ...] = (
    "hydroarm.actuators.base_actuator",
    "hydroarm.actuators.chamber",
    "hydroarm.actuators.fluid",
    "hydroarm.actuators.friction",
    "hydroarm.actuators.kernel",
    "hydroarm.actuators.linkage",
    "hydroarm.actuators.orifice",
    "hydroarm.actuators.relief_valve",
    "hydroarm.actuators.servo_valve",
    "hydroarm.control._bsmc_kernel",
    "hydroarm.control._fused_kernel",
    "hydroarm.control._fuzzy_kernel",
    "hydroarm.control.observer",
    "hydroarm.control.pid",
    "hydroarm.gym._batch",
    "hydroarm.rig.safety",
    "hydroarm.sim._dopri",
    "hydroarm.sim._loop",
    "hydroarm.sensors",
    "hydroarm.sim._rigid",
    "hydroarm.sim._rk4",
    "hydroarm.sim.step",
)

#: Modules that compile nothing but whose values the kernels compile in as constants.
CONSTANT_FILES: tuple[str, ...] = (
    "hydroarm._layout",
    "hydroarm.control.interface",
)


def kernel_paths(names: tuple[str, ...] = KERNEL_FILES) -> list[Path]:
    """The source files of ``names`` (default :data:`KERNEL_FILES`), found without importing them
    (importing one would compile its kernels before the cache folder is set)."""
    import importlib.util

    out = []
    for name in names:
        package, module = name.rsplit(".", 1)
        spec = importlib.util.find_spec(package)  # imports only the parents of `package`
        if spec is None or not spec.submodule_search_locations:
            raise ImportError(f"hydroarm kernel package {package} not found")
        path = Path(list(spec.submodule_search_locations)[0]) / f"{module}.py"
        if not path.is_file():
            raise ImportError(f"hydroarm kernel module {name} not found at {path}")
        out.append(path)
    return out


def digest() -> str:
    """A short digest of the kernels' source (and of the Python version numba compiles for)."""
    h = hashlib.sha256(f"{sys.version_info[:2]}".encode())
    for path in kernel_paths(KERNEL_FILES + CONSTANT_FILES):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _user_cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME")
    return Path(base) if base else Path.home() / ".cache"


def cache_dir() -> Path:
    """The folder numba uses for this version of the kernels."""
    return _user_cache() / "hydroarm" / "numba" / digest()


_MARK = "HYDROARM_NUMBA_CACHE_DIR"  # what configure() set, so a subprocess recomputes its own


def configure() -> str | None:
    """Point numba's cache at :func:`cache_dir` unless the user has set ``NUMBA_CACHE_DIR``;
    returns the folder used (None: the user's setting, or no writable cache folder)."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env and env != os.environ.get(_MARK):
        return None
    try:
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ImportError):
        return None  # numba falls back to its own locations
    os.environ["NUMBA_CACHE_DIR"] = os.environ[_MARK] = str(folder)  # numba imported later, subprocesses
    if "numba" in sys.modules:  # imported already: its config was read; set it directly
        from numba.core import config

        config.CACHE_DIR = str(folder)
    return str(folder)
