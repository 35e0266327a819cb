"""A whole rig run from a rig TOML and a scenario: what ``hydroarm rig run`` does.

:func:`run_rig` loads the rig config and the scenario, builds the scenario's controller with its
nominal model (:func:`hydroarm.sim.simulate.build_controller`, the simulator's factory), makes
the rig (:func:`make_rig`), reads the start pose, builds the reference (an approach from that
pose, then the scenario's trajectory: :func:`hydroarm.rig.reference.reference_table`) and runs
:func:`hydroarm.rig.loop.run_loop` with the config's safety limits, logging to
``<log.directory>/<time>-<scenario>-<controller>/``. SIGTERM is turned into ``SystemExit`` for
the whole run and the rig is a context manager, so every way out writes the safe command.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hydroarm.errors import ScenarioError
from hydroarm.rig.base import Rig
from hydroarm.rig.config import RigConfig, load_rig_config
from hydroarm.rig.loop import LoopReport, run_loop
from hydroarm.rig.reference import reference_table
from hydroarm.rig.safety import SafetyLimits
from hydroarm.rig.signals import terminate_as_exit

__all__ = ["build_rig_controller", "make_rig", "run_rig"]

APPROACH_S = 2.0  # [s] default approach time
APPROACH_MIN_DEG = 1.0  # [deg] a start this far from q_d(0) gets an approach segment ...
APPROACH_MIN_SPEED = 0.05  # [rad/s] ... and so does a trajectory that starts moving faster than this


def make_rig(config: RigConfig, scenario=None) -> Rig:
    """The :class:`Rig` a config describes (``scenario``: the plant of a ``"sim"`` rig)."""
    if config.kind == "nidaq":
        from hydroarm.rig.nidaq import NidaqRig

        return NidaqRig(config)
    if config.kind == "udp":
        from hydroarm.rig.udp import UdpRig

        return UdpRig.from_section(config.udp)
    if scenario is None:
        raise ScenarioError("a 'sim' rig needs a scenario for its plant")
    from hydroarm.rig.sim_rig import SimRig

    return SimRig(scenario, sim=config.sim, rate_hz=config.rate_hz)


def build_rig_controller(scenario, name: str | None, rate_hz: float):
    """The scenario's controller (or ``name``: built-in, registered or ``module:Class``) at the
    loop's period, with its nominal model: :func:`hydroarm.sim.simulate.build_controller`."""
    from hydroarm.sim.simulate import build_controller

    return build_controller(scenario, name, dt=1.0 / rate_hz)


def _default_out(config: RigConfig, scenario, controller_name: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    safe = controller_name.replace(":", ".").replace("/", "_")
    return Path(config.log.directory) / f"{stamp}-{scenario.name}-{safe}"


def run_rig(rig_config: str | Path | RigConfig, scenario_name: str, controller=None, *,
            duration: float | None = None, approach_s: float | None = None, out: str | Path | None = None,
            viz: bool = False, overrides: dict | None = None, rig_overrides: dict | None = None,
            realtime: bool = True, rt_priority: int | None = None, announce=print) -> LoopReport:
    """Run ``scenario_name`` with ``controller`` on the rig of ``rig_config`` (a shipped name, a
    TOML path or a :class:`RigConfig`).

    ``controller``: a name (built-in, registered or ``module:Class``; default the scenario's) or a
    controller object whose ``dt`` is the rig's period (1 / ``rate_hz``).

    ``duration``: of the trajectory [s] (default the scenario's); ``approach_s``: time to move
    from the start pose (at rest) to q_d(0), q̇_d(0) (default 2 s when they differ by more than
    1° or the trajectory starts faster than 0.05 rad/s, else 0);
    ``out``: log folder; ``viz``: live MeshCat view; ``realtime``: pace a ``"sim"`` rig to the
    wall clock; ``rt_priority``: SCHED_FIFO priority for the loop where allowed. ``announce`` gets
    progress lines.
    """
    from hydroarm.arm import load_arm
    from hydroarm.sim import load_scenario
    from hydroarm.sim.simulate import resolve_urdf

    config = rig_config if isinstance(rig_config, RigConfig) else load_rig_config(rig_config, rig_overrides)
    scenario = load_scenario(scenario_name, overrides)
    if controller is None or isinstance(controller, str):
        controller = build_rig_controller(scenario, controller, config.rate_hz)
    arm = load_arm(resolve_urdf(scenario.plant.urdf or scenario.arm.urdf))
    duration = scenario.duration if duration is None else float(duration)
    if not duration > 0.0:
        raise ScenarioError(f"--duration must be > 0 [s], got {duration!r}")
    label = getattr(controller, "name", "") or type(controller).__name__
    out = Path(out) if out is not None else _default_out(config, scenario, label)
    limits = SafetyLimits.from_section(config.safety)
    with terminate_as_exit():
        rig = make_rig(config, scenario)
        with rig:
            m = rig.read()
            q0 = np.asarray(m.q)
            first = reference_table(scenario.reference, config.rate_hz, 1.0 / config.rate_hz, arm, q0)
            if approach_s is None:  # the trajectory starts away from the arm, or moving: approach it
                far = np.degrees(np.abs(first[0][0] - q0)).max() > APPROACH_MIN_DEG
                moving = np.abs(first[1][0]).max() > APPROACH_MIN_SPEED
                approach_s = APPROACH_S if far or moving else 0.0
            ref = reference_table(scenario.reference, config.rate_hz, duration, arm, q0, approach_s)
            if approach_s > 0:
                pay = scenario.payload.mass_at
                payload = lambda t: pay(max(0.0, t - approach_s))  # noqa: E731 - the schedule after the approach
            else:
                payload = scenario.payload.mass_at
            announce(f"hydroarm rig run: {label} on {config.name} ({config.kind}, {rig.clock} clock) at "
                     f"{config.rate_hz:g} [Hz]: {scenario.name}, approach {approach_s:g} [s] + {duration:g} [s]; "
                     f"log {out}")
            check_rig_scenario(rig, scenario, config)
            feed = None
            if viz:
                from hydroarm.rig.live import LiveFeed

                feed = LiveFeed(arm)
            report = run_loop(rig, controller, ref, rate_hz=config.rate_hz, samples=len(ref[0]), limits=limits,
                            log_dir=out, scenario=scenario, payload_kg=payload, arm=arm, viz=feed,
                            realtime=realtime, chunk_s=config.log.chunk_s, rt_priority=rt_priority,
                            pacing=config.pacing.to_pacing(),
                            meta={"rig_config": config.name, "rig_kind": config.kind, "approach_s": approach_s,
                                  "scenario": scenario.name},
                            files={"rig.toml": config.to_toml()})
    return check_deadlines(report, config.safety.max_missed_deadlines_pct)


def check_rig_scenario(rig, scenario, config) -> None:
    """ScenarioError when the rig announced a scenario (a virtual rig's INFO) whose arm, plant or
    payload schedule differ from ``scenario``'s: the log would describe a run that did not happen."""
    from hydroarm.rig.protocol import IDENTITY_SECTIONS, scenario_identity

    info = getattr(rig, "info", None) or {}
    theirs = info.get("scenario_id")
    if theirs is None or theirs == scenario_identity(scenario):
        return
    where = f" on port {config.udp.port}" if config.kind == "udp" else ""
    raise ScenarioError(
        f"the virtual rig{where} serves scenario {info.get('scenario') or '?'!r}, whose "
        f"{', '.join(IDENTITY_SECTIONS)} differ from {scenario.name!r}'s: start it with "
        f"`hydroarm rig virtual --scenario {scenario.name}` (same --set overrides), or run its scenario")


def check_deadlines(report: LoopReport, max_pct: float) -> LoopReport:
    """A completed run on a wall clock (a bench, a virtual rig) that missed more than ``max_pct`` %
    of its deadlines becomes ``degraded`` (its log's meta.json says so too): its timing does not
    describe a real-time run. On a simulated clock the plant waits for the loop, so a late
    period changes nothing and is not counted against the run."""
    import json

    pct = (report.timing or {}).get("missed_deadlines_pct")
    if report.status != "completed" or report.clock != "wall" or pct is None or not pct > max_pct:
        return report
    report.status = "degraded"
    report.reason = (f"missed {pct:.1f} % of the deadlines, more than safety.max_missed_deadlines_pct = "
                     f"{max_pct:g} %: the loop did not keep its rate")
    if report.log_dir:
        meta_path = Path(report.log_dir) / "meta.json"
        try:
            meta = json.loads(meta_path.read_text())
            meta.update(status=report.status, message=report.reason)
            meta_path.write_text(json.dumps(meta, indent=2))
        except (OSError, ValueError):
            pass
    return report
