"""A URDF validated once is not parsed again: :func:`hydroarm.arm.load_arm` keeps the joints and
link masses it reads of a file (after yourdfpy validated it) under the file's content hash, so a
later process need not import yourdfpy (about a second with trimesh and scipy.spatial). The
cached structure must equal a fresh parse, a changed file must be parsed again, and a damaged
entry must be ignored."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydroarm import arm as arm_mod
from hydroarm.arm import example_robot_urdf, load_arm
from hydroarm.errors import UrdfError

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "urdf").glob("*.urdf"))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty URDF cache of this test (the user's own cache is left alone)."""
    monkeypatch.setattr("hydroarm._jit_cache._user_cache", lambda: tmp_path / "cache")
    monkeypatch.setattr(arm_mod, "_STRUCTURES", {})
    return tmp_path / "cache" / "hydroarm" / "urdf"


def _fresh(path: Path):
    return arm_mod._structure_of(arm_mod._parse_urdf(path))


@pytest.mark.parametrize("path", [*SHIPPED, example_robot_urdf("ur_description/urdf/ur5_robot.urdf")],
                         ids=lambda p: p.name)
def test_the_cached_structure_equals_a_fresh_parse(cache, path):
    first = arm_mod._read_structure(path)
    assert first == _fresh(path)
    assert len(list(cache.glob("*.json"))) == 1
    arm_mod._STRUCTURES.clear()  # a new process: only the file cache is left
    again = arm_mod._read_structure(path)
    assert again == first and again is not first


def test_a_changed_file_is_parsed_again(cache, tmp_path):
    src = (ROOT / "urdf" / "hydroarm.urdf").read_text()
    path = tmp_path / "arm.urdf"
    path.write_text(src)
    good = load_arm(path)
    assert len(list(cache.glob("*.json"))) == 1
    # the same size, a negative mass: only the content tells the two files apart
    bad = src.replace('<mass value="5.0"/>', '<mass value="-5."/>', 1)
    assert bad != src and len(bad) == len(src)
    path.write_text(bad)
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10**9))
    with pytest.raises(UrdfError, match="a mass must be finite and >= 0"):
        load_arm(path)
    path.write_text(src)
    assert np.isclose(load_arm(path).model.inertias[2].mass, good.model.inertias[2].mass)


def test_a_damaged_entry_is_ignored_and_rewritten(cache):
    path = ROOT / "urdf" / "hydroarm.urdf"
    want = arm_mod._read_structure(path)
    (entry,) = cache.glob("*.json")
    for damage in ("{not json", '{"joints": [[1]]}', ""):
        entry.write_text(damage)
        arm_mod._STRUCTURES.clear()
        assert arm_mod._read_structure(path) == want
        assert arm_mod._Structure.from_json(entry.read_text()) == want


def test_a_later_process_does_not_import_yourdfpy(tmp_path):
    code = ("import sys; from hydroarm.arm import load_arm; a = load_arm(); "
            "print('yourdfpy' in sys.modules, a.model.nq, round(sum(i.mass for i in a.model.inertias), 9))")
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
            for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    first, second = (r.stdout.split() for r in runs)
    assert first[0] == "True" and second[0] == "False"  # parsed and validated once, then read from the cache
    assert first[1] == second[1] == "3" and float(first[2]) > 0.0
    assert second[2] == first[2]  # the same arm (total mass) from the cached structure
