"""min_tension / max_tension of a run cover every control step: the run, a fault, the safe stop
(issue 22: counted only while RUNNING, a slack cable's 0 N after the fault was reported as 0.807 N)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from cdpr_controller_sim import SLACK_CABLE, ControllerConfig, SimpleTrajectory
from cdpr_controller_sim.experiment import ControllerSimulation


def _with_cable_ramp(robot, pose, cable: int, delta: float, duration: float = 1.5) -> SimpleTrajectory:
    """Stationary platform, cable ``cable`` (0-based) commanded ``delta`` [m] longer (smoothstep)."""
    times = np.arange(0.0, duration + 1e-9, 0.01)
    poses = np.repeat(np.asarray(pose)[None], times.size, axis=0)
    pos = robot.cable_lengths(poses)
    s = np.clip(times, 0.0, 1.0)
    pos[:, cable] += delta * s ** 3 * (10 - 15 * s + 6 * s * s)
    zeros = np.zeros_like(pos)
    return SimpleTrajectory(times, pos, np.gradient(pos, times, axis=0), zeros, poses, list(robot.cable_names))


def test_tension_extremes_include_the_fault_and_the_stop(robot, start_pose):
    config = ControllerConfig.default()
    config = replace(config, faults=replace(config.faults, trajectory_consistency_tolerance=0.2))
    tr = _with_cable_ramp(robot, start_pose, cable=4, delta=0.03)
    sim = ControllerSimulation(robot, None, config)
    sim.hold(start_pose)
    sim.load(tr)
    seen = []                                    # the oracle: every step's tensions, whatever the state
    states = set()
    for _ in range(int(round((tr.times[-1] + config.fault_hold_time) / sim.dt))):
        sim.advance(sim.dt, stop_when_finished=False)
        seen.append(sim.last_tensions.copy())
        states.add(sim.state)
    seen = np.array(seen)
    res = sim.result(compare=False)
    assert res.faults[0].code == SLACK_CABLE and len(states) == 2           # RUNNING, then FAULTED
    assert res.min_tension == float(seen.min()) and res.max_tension == float(seen.max())
    assert res.min_tension < robot.t_min                                      # the slack cable is in it
    running_only = seen[: int(round(res.faults[0].time / sim.dt))]
    assert res.min_tension < running_only.min()                               # ... after the fault, too
