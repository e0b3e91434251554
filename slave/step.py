"""The slave step of docs/design.md: sense -> force -> automaton -> wave in -> wave out.

Pure: the world's sensing is the caller's, and what is sent is the node's
(slave.node frames and codes the values the step returns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from telehaptic.common import vfh, wave
from telehaptic.common.automaton import Guidance, State, body_distances, guide
from telehaptic.common.config import Config
from telehaptic.common.deadband import CoderState, Deadband, code
from telehaptic.common.kinematics import Pose, limit_command
from telehaptic.common.operator import PdState, pd_autopilot
from telehaptic.common.reconstruction import ReconState, reconstruct
from telehaptic.common.sonar import SONAR_DIR, SONAR_XY_M, sonar_points, to_world
from telehaptic.common.wire import CmdMsg, WaveMsg, sample32

from .fast import PRF_FORCE, VFH_KERNELS


@dataclass(frozen=True)
class SlaveParams:
    cfg: Config
    algorithm: str  # "prf" | "vfh"
    goal: tuple[float, float, float]  # x, y, radius (m)
    world_size_m: tuple[float, float]
    dt_s: float
    band: Deadband
    exact_link: bool = True  # constant delay, no loss: unsent ticks are withheld samples
    held_force_band: Deadband | None = None  # deadband.signal "force": the port holds F_s in this band

    def __post_init__(self) -> None:
        if self.algorithm not in ("prf", "vfh"):
            raise ValueError(f"algorithm must be prf or vfh, not {self.algorithm!r}")


@dataclass(frozen=True)
class SlaveState:
    tick: int = 0
    guidance: Guidance = Guidance(State.NO_OBSTACLE, 0.0, 0.0)
    vfh: vfh.VfhState | None = None
    force_s: float = 0.0
    force_vec: tuple[float, float] = (0.0, 0.0)
    recon: ReconState = ReconState()
    omega_cmd_radps: float = 0.0  # the latest omega_m from the master
    speed_mps: float = 0.0  # the last commanded linear speed
    port_force_n: float = 0.0  # the force the port uses: F_s, or F_s held by its deadband
    force_coder: CoderState = CoderState()  # the deadband on F_s (deadband.signal "force")
    heading_offset_rad: float = 0.0  # operator.heading "local": the operator's latest intent
    local_pd: PdState = PdState()  # operator.heading "local": eq. 4-2 on the robot's own heading
    smoothed_force_n: float = 0.0  # vfh.force_lowpass_s > 0: F_s through the first-order low-pass


@dataclass(frozen=True)
class SlaveOutput:
    v_mps: float
    omega_radps: float
    u_s: float
    xdot_s: float
    v_s: float
    force_s: float  # F_s as the force generator made it
    guidance: Guidance
    perception: Perception | None  # the one this tick used, when it brought a new one
    vfh_result: vfh.VfhResult | None = field(default=None, repr=False)
    port_force_n: float = 0.0  # the force the wave carries: F_s, or F_s held by its deadband


def initial_state(params: SlaveParams) -> SlaveState:
    grid = vfh.initial_state(*params.world_size_m, params.cfg.vfh) if params.algorithm == "vfh" else None
    return SlaveState(vfh=grid)


@dataclass(frozen=True)
class Perception:
    """What one perception step concluded: the force and the automaton's guidance."""

    pose: Pose  # where the robot was when the sonars fired
    force_s: float
    force_vec: tuple[float, float]
    guidance: Guidance
    vfh_state: vfh.VfhState | None
    vfh_result: vfh.VfhResult | None = field(default=None, repr=False)


def perceive(
    prev: Guidance,
    vfh_state: vfh.VfhState | None,
    speed_mps: float,
    params: SlaveParams,
    pose: Pose,
    ranges: np.ndarray,
) -> Perception:
    """Force generation (PRF or VFH+) and the automaton from fresh sonar ranges.

    Pure like the step; the slave process may run it on its own thread at the
    perception rate while the wave loop runs faster (docs/design.md).
    """
    cfg = params.cfg
    pts_robot = sonar_points(ranges)
    pts_world = to_world(pts_robot, pose.x_m, pose.y_m, pose.phi_rad)
    goal_xy = params.goal[:2]
    vfh_result, avoid_dir = None, None
    if params.algorithm == "prf":
        seen = ranges < cfg.sonar.max_range_m
        force_vec, force = PRF_FORCE(pts_robot[seen], np.array([speed_mps, 0.0]), cfg.prf)
    else:
        if vfh_state is None:
            raise ValueError("a VFH+ perception needs the certainty grid (initial_state makes it)")
        c, s = math.cos(pose.phi_rad), math.sin(pose.phi_rad)
        rot = np.array([[c, -s], [s, c]])
        sensor_xy = SONAR_XY_M @ rot.T + np.array([pose.x_m, pose.y_m])
        scan = vfh.VfhScan(pose.x_m, pose.y_m, pose.phi_rad, speed_mps, goal_xy, sensor_xy, SONAR_DIR @ rot.T, ranges)
        robot = vfh.VfhRobot(cfg.sonar.max_range_m, cfg.robot.swing_radius_m, cfg.robot.max_turn_rate_radps)
        vfh_result, vfh_state = vfh.vfh_step(vfh_state, scan, robot, cfg.vfh, VFH_KERNELS)
        force_vec, force, avoid_dir = vfh_result.force_vec, vfh_result.force, vfh_result.direction_rad
    guidance = guide(
        prev,
        pose.x_m,
        pose.y_m,
        pose.phi_rad,
        goal_xy,
        params.goal[2],
        body_distances(pts_robot, cfg.robot.body_radius_m),
        pts_world,
        cfg.automaton,
        avoid_dir,
    )
    return Perception(pose, force, (float(force_vec[0]), float(force_vec[1])), guidance, vfh_state, vfh_result)


def slave_step(
    state: SlaveState,
    params: SlaveParams,
    pose: Pose,
    ranges: np.ndarray | None,
    wave_in: WaveMsg | None,
    cmd_in: CmdMsg | None,
    perception: Perception | None = None,
    command_scale: float = 1.0,
) -> tuple[SlaveOutput, SlaveState]:
    """One tick. With `ranges` the step perceives first; a `perception` made elsewhere
    (the slave process's perception thread) is used as it is; with neither, the
    force and the guidance are held. `command_scale` (the node's watchdog, 1 = fresh
    commands) scales the robot's command like another of the automaton's caps."""
    cfg, dt, b = params.cfg, params.dt_s, params.cfg.wave.b
    if ranges is not None:
        perception = perceive(state.guidance, state.vfh, state.speed_mps, params, pose, ranges)
    force, force_vec, guidance, vfh_state = state.force_s, state.force_vec, state.guidance, state.vfh
    vfh_result = None
    if perception is not None:
        force, force_vec, guidance = perception.force_s, perception.force_vec, perception.guidance
        vfh_state, vfh_result = perception.vfh_state, perception.vfh_result
    # vfh.force_lowpass_s: the port's force is VFH+'s F_s low-passed (first order), so that its
    # steps and ramps (Fig. 5-1) leave the band less often
    smoothed, tau = force, cfg.vfh.force_lowpass_s if params.algorithm == "vfh" else 0.0
    if tau > 0.0:
        smoothed = state.smoothed_force_n + dt / (tau + dt) * (force - state.smoothed_force_n)
    # deadband.signal "force" (section 4-2-1): the band codes F_s itself, eq. 3-10/3-11 on the force
    port_force, force_coder = smoothed, state.force_coder
    if params.held_force_band is not None:
        changed, force_coder = code(state.force_coder, smoothed, params.held_force_band)
        port_force = smoothed if changed else state.port_force_n
    omega_cmd = cmd_in.omega_radps if cmd_in is not None else state.omega_cmd_radps
    offset, local_pd = state.heading_offset_rad, state.local_pd
    if cfg.operator.heading == "local":
        if cmd_in is not None and cmd_in.heading_offset_rad is not None:
            offset = cmd_in.heading_offset_rad
        omega_cmd, local_pd = _local_heading(guidance, offset, pose, local_pd, params)
    # wave in: u_s(t) = u_m(t - tau), reconstructed when nothing arrived (eq. 3-8, 3-12 ... 3-15)
    received = (wave_in.values[0], wave_in.energy_j) if wave_in is not None else None
    u_s, recon = reconstruct(state.recon, received, dt, params.band, cfg.reconstruction.strategy, params.exact_link)
    xdot_cmd = wave.slave_decode_velocity(u_s, port_force, b)  # eq. 3-7
    if guidance.takeover_v_mps is not None:  # unsafe: the slave drives
        v, omega = guidance.takeover_v_mps, guidance.takeover_omega_radps
    else:
        # the automaton's caps: ahead, and behind (its rear guard)
        v = max(-guidance.reverse_cap_mps, min(guidance.speed_cap_mps, xdot_cmd))
        v, omega = limit_command(v, omega_cmd, cfg.robot)
    v, omega = v * command_scale, omega * command_scale
    # wave out: the port's velocity is what the robot is commanded to do
    v_s = sample32(wave.slave_encode(v, port_force, b))  # eq. 3-7, a 32-bit sample (section 5-1-1)
    out = SlaveOutput(v, omega, u_s, xdot_cmd, v_s, force, guidance, perception, vfh_result, port_force)
    new_state = SlaveState(
        state.tick + 1,
        guidance,
        vfh_state,
        force,
        force_vec,
        recon,
        omega_cmd,
        v,
        port_force,
        force_coder,
        offset,
        local_pd,
        smoothed,
    )
    return out, new_state


def _local_heading(
    guidance: Guidance, offset_rad: float, pose: Pose, pd: PdState, params: SlaveParams
) -> tuple[float, PdState]:
    """operator.heading "local": eq. 4-2 closed on the robot, on its own heading of this tick,
    towards the operator's intent: gamma_c (as the automaton has it now) plus the offset
    the operator chose from the gamma_c it saw. The round trip delays the intent, never
    the loop. In unsafe the slave drives anyway, at the goal it stops: the PD lets go."""
    if guidance.state in (State.UNSAFE, State.AT_GOAL):
        return 0.0, PdState()
    return pd_autopilot(pd, guidance.gamma_rad + offset_rad, pose.phi_rad, params.dt_s, params.cfg.operator)
