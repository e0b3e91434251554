"""Simulated sessions: both steps and the link in one process, on virtual time.

The loop of one tick k (t = k dt):
  slave  receives what the m2s link delivered by t, senses (every
         `perception_divider` ticks), steps, and sends on s2m;
  world  moves the robot along the commanded arc; a contact ends the run;
  master receives what s2m delivered by t, steps, and sends on m2s.
Deterministic for a seed: one SeedSequence spawns the generators of the start
pose, the sonar noise and each link direction.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from telehaptic.common.config import Config
from telehaptic.common.kinematics import Pose
from telehaptic.common.maps import MapSpec
from telehaptic.common.metrics import RunningRms
from telehaptic.common.reconstruction import ChannelEnergy
from telehaptic.common.wire import CmdMsg, GuideMsg, WaveMsg
from telehaptic.master.operators import Autopilot
from telehaptic.master.step import MasterParams, master_step
from telehaptic.master.step import initial_state as master_initial
from telehaptic.netem.delayline import DelayLine, LinkParams
from telehaptic.slave.step import SlaveParams, slave_step
from telehaptic.slave.step import initial_state as slave_initial
from telehaptic.slave.world import World

from .inbox import Inbox
from .session import SessionOptions, apply_options, band_of
from .summary import StreamTally, build_summary, counted


@dataclass
class Trace:
    """Per-tick series kept when asked (figures, telemetry, tests)."""

    t_s: list = field(default_factory=list)
    x_m: list = field(default_factory=list)
    y_m: list = field(default_factory=list)
    phi_rad: list = field(default_factory=list)
    force_s: list = field(default_factory=list)
    force_m: list = field(default_factory=list)
    v_mps: list = field(default_factory=list)
    state: list = field(default_factory=list)
    s2m_sent: list = field(default_factory=list)
    m2s_sent: list = field(default_factory=list)


def start_pose(spec: MapSpec, cfg: Config, rng: np.random.Generator) -> Pose:
    """The map's start, perturbed by up to start_jitter_m and start_jitter_deg."""
    r = cfg.session.start_jitter_m * math.sqrt(rng.random())
    a = 2.0 * math.pi * rng.random()
    dphi = math.radians(cfg.session.start_jitter_deg) * (2.0 * rng.random() - 1.0)
    return Pose(spec.start[0] + r * math.cos(a), spec.start[1] + r * math.sin(a), spec.start_theta_rad + dphi)


def run_sim(opts: SessionOptions, base_cfg: Config, spec: MapSpec, trace: Trace | None = None,
            telemetry=None) -> dict:
    """Run one simulated session and return its summary (CONTRACT.md); with a
    `telemetry.Telemetry`, log it on the virtual clock as it runs."""
    cfg = apply_options(base_cfg, opts)
    band = band_of(cfg)
    rate = cfg.session.rate_hz
    dt = 1.0 / rate
    seeds = np.random.SeedSequence(opts.seed).spawn(5)
    rng_start, rng_sonar, rng_m2s, rng_s2m, rng_epoch = (np.random.default_rng(s) for s in seeds)
    epoch_slave, epoch_master = (int(x) for x in rng_epoch.integers(0, 2**32, size=2))
    lc = cfg.link
    link = LinkParams(delay_s=lc.delay_s, jitter_s=lc.jitter_ms / 1000.0, loss=lc.loss, outages=lc.outages_s)
    m2s, s2m = DelayLine(link, rng_m2s), DelayLine(link, rng_s2m)

    world = World(spec, cfg.robot, cfg.sonar, start_pose(spec, cfg, rng_start))
    exact = lc.loss == 0.0 and lc.jitter_ms == 0.0 and not lc.outages_s   # the supervisor's credit is exact
    sp = SlaveParams(cfg, opts.algorithm, spec.goal, spec.size_m, dt, band, epoch_slave, exact)
    mp = MasterParams(cfg, dt, band, epoch_master, Autopilot(cfg.operator, cfg.wheel), exact)
    slave, master = slave_initial(sp), master_initial(mp)
    in_wave_s, in_cmd_s = Inbox(WaveMsg), Inbox(CmdMsg)
    in_wave_m, in_guide_m = Inbox(WaveMsg), Inbox(GuideMsg)
    tallies = {k: StreamTally() for k in ("m2s_wave", "m2s_cmd", "s2m_wave", "s2m_guide")}
    fwd, bwd = ChannelEnergy(), ChannelEnergy()
    delay_ticks = int(round(lc.delay_s * rate))
    force_history: deque[float] = deque([0.0] * (delay_ticks + 1), maxlen=delay_ticks + 1)
    transparency = RunningRms()
    path_length, min_clearance = 0.0, world.clearance_m()
    max_ticks = int(math.ceil(cfg.session.time_limit_s * rate))
    divider = cfg.session.perception_divider
    outcome, collision, k = "timed_out", None, 0
    tel = telemetry

    def sender(line: DelayLine, key: str, stream: str, t_ns: int):
        return counted(lambda d: line.send(t_ns, d, key), tel, stream, t_ns)

    for k in range(max_ticks):
        t_ns = int(round(k * 1e9 / rate))
        # --- slave -------------------------------------------------------------
        arrived = m2s.receive(t_ns)
        wave_in = in_wave_s.take([p for key, p in arrived if key == "wave"])
        cmd_in = in_cmd_s.take([p for key, p in arrived if key == "cmd"])
        ranges = world.sense(rng_sonar) if k % divider == 0 else None
        pose = world.pose
        speed_before = slave.speed_mps                     # the speed the perception uses
        s_out, slave = slave_step(slave, sp, pose, ranges, wave_in, cmd_in, t_ns)
        if tel is not None and ranges is not None:
            tel.perception(t_ns, pose, ranges, speed_before, s_out.guidance, s_out.vfh_result, slave.vfh)
        tallies["s2m_wave"].tick(s_out.wave_msg, sender(s2m, "wave", "s2m_wave", t_ns))
        tallies["s2m_guide"].tick(s_out.guide_msg, sender(s2m, "guide", "s2m_guide", t_ns), values=6, coded=False)
        # --- world -------------------------------------------------------------
        new_pose = world.move(s_out.v_mps, s_out.omega_radps, dt)
        path_length += math.hypot(new_pose.x_m - pose.x_m, new_pose.y_m - pose.y_m)
        min_clearance = min(min_clearance, world.clearance_m())
        # --- master ------------------------------------------------------------
        arrived = s2m.receive(t_ns)
        wave_in_m = in_wave_m.take([p for key, p in arrived if key == "wave"])
        guide_in = in_guide_m.take([p for key, p in arrived if key == "guide"])
        m_out, master = master_step(master, mp, wave_in_m, guide_in, t_ns)
        tallies["m2s_wave"].tick(m_out.wave_msg, sender(m2s, "wave", "m2s_wave", t_ns))
        tallies["m2s_cmd"].tick(m_out.cmd_msg, sender(m2s, "cmd", "m2s_cmd", t_ns), coded=False)
        # --- observers ---------------------------------------------------------
        fwd = fwd.step(m_out.u_m, s_out.u_s, dt)                            # eq. 3-18, forward
        bwd = bwd.step(s_out.v_s, m_out.v_m, dt)                            # and backward
        force_history.append(s_out.force_s)
        transparency.add(m_out.force_m - force_history[0])
        if trace is not None:
            _record(trace, (k + 1) * dt, new_pose, s_out, m_out)
        if tel is not None:
            tel.state(t_ns, int(s_out.guidance.state))
            tel.tick(t_ns, slave_values(s_out, slave.omega_cmd_radps, pose, new_pose, dt) | master_values(m_out) | {
                "/energy/forward_j": fwd.energy_j, "/energy/backward_j": bwd.energy_j},
                (new_pose.x_m, new_pose.y_m, new_pose.phi_rad))
        hit = world.contact()
        if hit is not None:
            outcome = "collided"
            collision = {"time_s": round((k + 1) * dt, 6), "x_m": round(new_pose.x_m, 4),
                         "y_m": round(new_pose.y_m, 4), "hit": hit}
            break
        if math.hypot(new_pose.x_m - spec.goal[0], new_pose.y_m - spec.goal[1]) <= spec.goal[2]:
            outcome = "reached_goal"
            break
    time_s = (k + 1) * dt
    rejected = {"m2s_wave": in_wave_s.rejected, "m2s_cmd": in_cmd_s.rejected,
                "s2m_wave": in_wave_m.rejected, "s2m_guide": in_guide_m.rejected}
    return build_summary(
        cfg, opts, spec.name, outcome, time_s, path_length, min_clearance,
        {name: t.as_tuple() for name, t in tallies.items()}, rejected,
        fwd.min_j, bwd.min_j, transparency.value, collision,
        passive_ticks={"slave": slave.recon.passive_ticks, "master": master.recon.passive_ticks},
        link={"m2s_lost": m2s.counters.lost_packets, "s2m_lost": s2m.counters.lost_packets})


def actual_motion(before: Pose, after: Pose, dt_s: float) -> tuple[float, float]:
    """The robot's measured (v, omega) over one tick, from its poses."""
    dx, dy = after.x_m - before.x_m, after.y_m - before.y_m
    v = (dx * math.cos(before.phi_rad) + dy * math.sin(before.phi_rad)) / dt_s
    dphi = math.remainder(after.phi_rad - before.phi_rad, 2.0 * math.pi)
    return v, dphi / dt_s


def slave_values(s_out, omega_cmd: float, before: Pose, after: Pose, dt_s: float) -> dict[str, float]:
    """The slave's telemetry scalars of one tick (entity -> value)."""
    v, omega = actual_motion(before, after, dt_s)
    return {"/force/F_s": s_out.force_s, "/wave/u_s": s_out.u_s, "/wave/v_s": s_out.v_s,
            "/robot/v_cmd": s_out.xdot_s, "/robot/omega_cmd": omega_cmd, "/robot/v": v, "/robot/omega": omega}


def master_values(m_out) -> dict[str, float]:
    return {"/force/F_m": m_out.force_m, "/wave/u_m": m_out.u_m, "/wave/v_m": m_out.v_m}


def _record(trace: Trace, t_s: float, pose: Pose, s_out, m_out) -> None:
    trace.t_s.append(t_s)
    trace.x_m.append(pose.x_m)
    trace.y_m.append(pose.y_m)
    trace.phi_rad.append(pose.phi_rad)
    trace.force_s.append(s_out.force_s)
    trace.force_m.append(m_out.force_m)
    trace.v_mps.append(s_out.v_mps)
    trace.state.append(int(s_out.guidance.state))
    trace.s2m_sent.append(s_out.wave_msg is not None)
    trace.m2s_sent.append(m_out.wave_msg is not None)
