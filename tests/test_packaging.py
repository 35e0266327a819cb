"""Installation: the import names map to the top-level folders, from any folder and from a wheel."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMPORTS = "import hydroarm, hydroarm.actuators, hydroarm.control, hydroarm.viz, hydroarm.urdf"


def test_imports_from_another_folder(tmp_path):
    code = IMPORTS + "; import hydroarm.urdf as u; print(u.path())"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).is_file()


def test_wheel_holds_every_package_and_data_file(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path), str(ROOT)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheel = next(tmp_path.glob("hydroarm-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("hydroarm/__init__.py", "hydroarm/actuators/__init__.py", "hydroarm/control/__init__.py",
                     "hydroarm/viz/__init__.py", "hydroarm/urdf/hydroarm.urdf", "hydroarm/urdf/generate.py",
                     "hydroarm/sim/__init__.py", "hydroarm/commands/run.py", "hydroarm/scenarios/paper-sim-sine.toml",
                     "hydroarm/control/data/fls1_gain_k1.toml", "hydroarm/control/data/fls2_gain_km.toml",
                     "hydroarm/gym/__init__.py"):
        assert required in names, required
    # the wheel imports on its own (dependencies from this environment), away from the source tree
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = dict(os.environ, PYTHONPATH=str(site), PYTHONSAFEPATH="1")
    code = IMPORTS + "; import hydroarm.urdf as u; print(u.path())"
    proc = subprocess.run([sys.executable, "-P", "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert str(site) in proc.stdout
