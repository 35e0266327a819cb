"""docs/rig.md stays true: the bring-up's first low-gain run works (on the simulated bench), and
the protocol table's sizes are the code's."""

import re
import shlex
import subprocess
from pathlib import Path

from hydroarm.rig import protocol as P
from hydroarm.sim import load_result

from .helpers import rig_command

DOC = Path(__file__).resolve().parents[2] / "docs" / "rig.md"


def test_first_low_gain_run_of_the_checklist_works_on_the_sim_rig(tmp_path):
    text = DOC.read_text()
    block = re.search(r"```text\n\s*(hydroarm rig run my-bench\.toml .*?)```", text, re.S).group(1)
    argv = shlex.split(block.replace("\\\n", " "))
    assert argv[:3] == ["hydroarm", "rig", "run"]
    args = argv[2:]  # run RIG_TOML ...
    args[args.index("my-bench.toml")] = "sim"
    args[args.index("--duration") + 1] = "1"
    args += ["--rig-set", "sim.start_at_limits=true", "--rig-set", "safety.watchdog_periods=1000",
             "--out", str(tmp_path / "run")]
    r = subprocess.run(rig_command(*args), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    log = load_result(tmp_path / "run")
    assert log.status == "completed" and len(log) == 3000  # 2 s approach + 1 s hold


def test_protocol_table_sizes():
    text = DOC.read_text()
    sizes = dict(re.findall(r"\| (HELLO|INFO|COMMAND|STATE|BYE) \d \|.*\| (\d+) B \|", text))
    assert {k: int(v) for k, v in sizes.items()} == {"HELLO": P.SIZES[P.HELLO], "INFO": P.SIZES[P.INFO],
                                                     "COMMAND": P.SIZES[P.COMMAND], "STATE": P.SIZES[P.STATE],
                                                     "BYE": P.SIZES[P.BYE]}
