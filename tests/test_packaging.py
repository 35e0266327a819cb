"""Installation: the import names map to the top-level folders, from any folder and from a wheel.

The wheel is built from a copy of the source tree, so the build leaves nothing (``build/``,
``*.egg-info``) in the checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMPORTS = "import hydroarm, hydroarm.actuators, hydroarm.control, hydroarm.viz, hydroarm.urdf"
# not part of the distribution: version control, environments, build output, caches, docs and tests
NOT_COPIED = shutil.ignore_patterns(".git", ".venv", "build", "dist", "out", "*.egg-info", "__pycache__",
                                    ".pytest_cache", ".ruff_cache", "docs", "tests", "benchmarks", "tools")


def _tree(root: Path) -> dict[str, float]:
    """Top-level entries of ``root`` and their modification times."""
    return {p.name: p.stat().st_mtime for p in root.iterdir()}


def test_imports_from_another_folder(tmp_path):
    code = IMPORTS + "; import hydroarm.urdf as u; print(u.path())"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).is_file()


def test_wheel_holds_every_package_and_data_file(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=NOT_COPIED)
    before = _tree(ROOT)
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(src)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert _tree(ROOT) == before, "the build wrote into the checkout"
    wheel = next(tmp_path.glob("hydroarm-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("hydroarm/__init__.py", "hydroarm/actuators/__init__.py", "hydroarm/control/__init__.py",
                     "hydroarm/viz/__init__.py", "hydroarm/urdf/hydroarm.urdf", "hydroarm/urdf/generate.py",
                     "hydroarm/urdf/hydroarm.hydraulics.toml",
                     "hydroarm/sim/__init__.py", "hydroarm/commands/run.py", "hydroarm/scenarios/paper-sim-sine.toml",
                     "hydroarm/control/data/fls1_gain_k1.toml", "hydroarm/control/data/fls2_gain_km.toml",
                     "hydroarm/study/engine.py", "hydroarm/studies/robustness.toml", "hydroarm/studies/speed.toml",
                     "hydroarm/gym/__init__.py", "hydroarm/identify/fit.py", "hydroarm/scenarios/excitation.csv",
                     "hydroarm/tune/search.py", "hydroarm/tunes/afbsmc-robust.toml",
                     "hydroarm/tunes/studies/robust-search.toml", "hydroarm/tunes/presets/afbsmc-robust.toml"):
        assert required in names, required
    # the wheel imports on its own (dependencies from this environment), away from the source tree
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = dict(os.environ, PYTHONPATH=str(site), PYTHONSAFEPATH="1")
    code = IMPORTS + "; import hydroarm.urdf as u; print(u.path()); hydroarm.actuators.ArmActuators.paper()"
    proc = subprocess.run([sys.executable, "-P", "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert str(site) in proc.stdout


def test_dir_lists_the_lazy_top_level_names():
    """``dir(hydroarm)`` shows the simulator's names before they are first used, and each resolves."""
    code = ("import hydroarm, sys; names = dir(hydroarm); "
            "print(int('hydroarm.sim' in sys.modules), *names); "
            "[getattr(hydroarm, n) for n in hydroarm.__all__]")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    loaded, *names = proc.stdout.split()
    assert loaded == "0", "dir() imported the simulator"
    assert {"simulate", "load_scenario", "load_result", "load_arm", "Arm", "__version__"} <= set(names)
    assert names == sorted(names)
