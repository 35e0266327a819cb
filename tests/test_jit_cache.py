"""The numba cache folder is keyed by the kernels' source (hydroarm/_jit_cache.py): every module
that compiles with numba is in the key, an edit of any of them gives another folder, and a
user's NUMBA_CACHE_DIR is left alone."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

from hydroarm import _jit_cache

PACKAGES = ("hydroarm", "hydroarm.actuators", "hydroarm.control", "hydroarm.viz")


def _package_files():
    seen = set()
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        for folder in spec.submodule_search_locations:
            for path in Path(folder).rglob("*.py"):
                if path.resolve() not in seen:
                    seen.add(path.resolve())
                    yield path.resolve()


def test_every_module_that_compiles_with_numba_is_in_the_key():
    compiling = {p for p in _package_files() if re.search(r"^\s*@(numba\.)?njit\b", p.read_text(), re.M)}
    keyed = {p.resolve() for p in _jit_cache.kernel_paths()}
    assert compiling, "no kernel module found: the search is broken"
    assert compiling == keyed, {"missing": sorted(map(str, compiling - keyed)),
                                "not compiling": sorted(map(str, keyed - compiling))}


def test_an_edit_of_any_kernel_gives_another_folder(tmp_path, monkeypatch):
    copies = []
    for path in _jit_cache.kernel_paths(_jit_cache.KERNEL_FILES + _jit_cache.CONSTANT_FILES):
        c = tmp_path / f"{len(copies)}_{path.name}"
        c.write_bytes(path.read_bytes())
        copies.append(c)
    monkeypatch.setattr(_jit_cache, "kernel_paths", lambda names=None: copies)
    before = _jit_cache.digest()
    assert _jit_cache.digest() == before  # deterministic
    for c in copies:
        text = c.read_bytes()
        c.write_bytes(text + b"\n# edited\n")
        assert _jit_cache.digest() != before, c.name
        c.write_bytes(text)
    assert _jit_cache.digest() == before


def test_configure_keeps_a_users_folder_and_sets_its_own_otherwise(tmp_path, monkeypatch):
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", config.CACHE_DIR)  # restored after the test
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    # set, then removed, so that monkeypatch restores it (or its absence) after configure() set it
    monkeypatch.setenv("HYDROARM_NUMBA_CACHE_DIR", "")
    monkeypatch.delenv("HYDROARM_NUMBA_CACHE_DIR")
    assert _jit_cache.configure() is None
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = _jit_cache.configure()
    assert folder == str(tmp_path / "cache" / "hydroarm" / "numba" / _jit_cache.digest())
    assert Path(folder).is_dir() and config.CACHE_DIR == folder
    # a subprocess inherits the variable it set and recomputes its own folder from it
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "other"))
    assert _jit_cache.configure() == str(tmp_path / "other" / "hydroarm" / "numba" / _jit_cache.digest())


def test_the_package_set_the_cache_folder_at_import():
    import os

    if os.environ.get("HYDROARM_NUMBA_CACHE_DIR") is None:
        pytest.skip("the user's NUMBA_CACHE_DIR is in force")
    assert os.environ["NUMBA_CACHE_DIR"].endswith(_jit_cache.digest())
