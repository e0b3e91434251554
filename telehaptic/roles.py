"""The slave and master processes: the same step functions as `telehaptic sim`,
on the wall clock at --rate-hz, over Zenoh.

Each role writes a report (JSON) that `telehaptic run` merges into the run
summary: its half of the streams, its loop statistics, and the time series
the passivity observer and the transparency error need from both ends.
"""

from __future__ import annotations

import json
import math
import secrets
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from telehaptic.common.config import Config
from telehaptic.common.maps import MapSpec
from telehaptic.common.wire import CmdMsg, GuideMsg, WaveMsg
from telehaptic.master.operators import Autopilot
from telehaptic.master.step import MasterParams, master_step
from telehaptic.master.step import initial_state as master_initial
from telehaptic.slave.step import Perception, SlaveParams, perceive, slave_step
from telehaptic.slave.step import initial_state as slave_initial
from telehaptic.slave.world import World

from .inbox import Inbox
from .loop import FixedRateLoop
from .session import SessionOptions, apply_options, band_of
from .summary import StreamTally, counted
from .sim import master_values, slave_values, start_pose
from .transport import Link

class Stop:
    """Set by SIGTERM/SIGINT: the loop ends at the next tick and the report is written."""

    def __init__(self) -> None:
        self.event = threading.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: self.event.set())


def _write_report(path: str | None, report: dict[str, Any]) -> None:
    if path:
        from telehaptic.cli import write_atomically
        write_atomically(path, json.dumps(report) + "\n")


def _wait_for_peer(link: Link, stop: Stop, role: str, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not link.peer_seen.wait(0.1):
        if stop.event.is_set() or time.monotonic() > deadline:
            print(f"telehaptic {role}: no {'master' if role == 'slave' else 'slave'} appeared within "
                  f"{timeout_s:g} s on session '{link.session_id}'", file=sys.stderr)
            return False
    return True


class PeerWait:
    """How long a role has been without its peer (liveliness); `expired` once that
    exceeds the timeout, so that a role waits, safe, for the peer to come back."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.gone_since: float | None = None

    def expired(self, alive: bool, now: float) -> bool:
        if alive:
            self.gone_since = None
        elif self.gone_since is None:
            self.gone_since = now
        return self.gone_since is not None and now - self.gone_since > self.timeout_s


def _sender(link: Link, key: str, stream: str, tel, t_ns: int):
    return counted(lambda d: link.send(key, d), tel, stream, t_ns)


def _period_ms(loop: FixedRateLoop) -> float:
    s = loop.starts_ns
    return (s[-1] - s[-2]) / 1e6 if len(s) > 1 else loop.dt_ns / 1e6


def run_slave(opts: SessionOptions, base_cfg: Config, spec: MapSpec, link: Link, report_path: str | None,
              tel=None) -> int:
    """The robot side. Exit 0 when the session ended (goal, collision or time limit), 1 when
    the master was lost or never came. `tel` (a telemetry.Telemetry) logs the session."""
    stop = Stop()
    cfg = apply_options(base_cfg, opts)
    band = band_of(cfg)
    rate = cfg.session.rate_hz
    dt = 1.0 / rate
    watchdog_s = cfg.transport.watchdog_s
    rng_start, rng_sonar = (np.random.default_rng(s) for s in np.random.SeedSequence(opts.seed).spawn(2))
    world = World(spec, cfg.robot, cfg.sonar, start_pose(spec, cfg, rng_start))
    # A real link may lose or bunch samples: the reconstruction credits nothing it cannot prove.
    refresh = int(round(cfg.transport.wave_refresh_s * rate))
    sp = SlaveParams(cfg, opts.algorithm, spec.goal, spec.size_m, dt, band, secrets.randbits(32), exact_link=False,
                     refresh_ticks=refresh)
    state = slave_initial(sp)
    started_ns = time.time_ns()           # nothing sent before this process started is acted on
    peer_wait = PeerWait(cfg.transport.peer_timeout_s)
    if not _wait_for_peer(link, stop, "slave", cfg.transport.peer_timeout_s):
        return 1
    in_wave, in_cmd = Inbox.since(WaveMsg, started_ns), Inbox.since(CmdMsg, started_ns)
    tally = {"s2m_wave": StreamTally(), "s2m_guide": StreamTally()}
    series: dict[str, list] = {"t_ns": [], "fwd_out_j": [], "bwd_in_j": [], "force_s": [], "x_m": [], "y_m": [],
                               "v_mps": [], "state": [], "sent": []}
    fwd_out = 0.0
    ctx = {"outcome": "timed_out", "reason": "time limit", "collision": None, "path": 0.0,
           "clearance": world.clearance_m(), "watchdog_ticks": 0, "last_cmd": time.monotonic(),
           "stops": [], "stopped_since": None}
    max_ticks = int(math.ceil(cfg.session.time_limit_s * rate))
    divider = cfg.session.perception_divider
    loop = FixedRateLoop(rate)
    # Perception slower than the wave loop runs on its own thread at its own rate,
    # so that its ~0.5 ms does not delay the haptic ticks; the loop takes the
    # newest result. At divider 1 it stays inline, as in the simulated session.
    threaded = divider > 1
    latest: dict[str, Any] = {"perception": None, "taken": None}
    done = threading.Event()

    def perception_thread() -> None:
        prev, grid = state.guidance, state.vfh

        def pstep(_: int) -> bool:
            nonlocal prev, grid
            pose = world.pose
            speed = latest.get("speed", 0.0)
            ranges = world.sense(rng_sonar)
            p = perceive(prev, grid, speed, sp, pose, ranges)
            prev, grid = p.guidance, p.vfh_state
            latest["perception"] = p
            if tel is not None:
                tel.perception(time.time_ns(), pose, ranges, speed, p.guidance, p.vfh_result, p.vfh_state)
            return not done.is_set()
        FixedRateLoop(rate / divider).run(pstep)

    if threaded:
        sys.setswitchinterval(0.0002)            # let the wave loop take the GIL back promptly
        worker = threading.Thread(target=perception_thread, name="perception", daemon=True)
        worker.start()

    t0_ns = time.time_ns()

    def step(k: int) -> bool:
        nonlocal state, fwd_out
        # Messages and series carry the tick's nominal time: each side integrates u^2 dt
        # per tick, so the passivity observer must compare them on the ticks' schedule
        # (a late tick that catches up would otherwise look like a burst of energy).
        now_ns = t0_ns + int(round(k * 1e9 * dt))
        wave_in = in_wave.take(link.drain("m2s/wave"))
        cmd_in = in_cmd.take(link.drain("m2s/cmd"))
        if cmd_in is not None:
            ctx["last_cmd"] = time.monotonic()
            if ctx.get("first_cmd_ns") is None:
                ctx["first_cmd_ns"] = cmd_in.time_ns
        pose = world.pose
        perception: Perception | None = None
        if threaded:
            p = latest["perception"]
            if p is not None and p is not latest["taken"]:
                perception = latest["taken"] = p
            ranges = None
        else:
            ranges = world.sense(rng_sonar) if k % divider == 0 else None
        speed_before = state.speed_mps
        out, state = slave_step(state, sp, pose, ranges, wave_in, cmd_in, now_ns, perception)
        latest["speed"] = out.v_mps
        if tel is not None and ranges is not None:
            tel.perception(now_ns, pose, ranges, speed_before, out.guidance, out.vfh_result, state.vfh)
        tally["s2m_wave"].tick(out.wave_msg, _sender(link, "s2m/wave", "s2m_wave", tel, now_ns))
        tally["s2m_guide"].tick(out.guide_msg, _sender(link, "s2m/guide", "s2m_guide", tel, now_ns),
                                values=6, coded=False)
        v, omega = out.v_mps, out.omega_radps
        now = time.monotonic()
        stopped = now - ctx["last_cmd"] > watchdog_s or not link.peer_alive.is_set()
        if stopped:
            v, omega = 0.0, 0.0                          # stale commands or no master: stop (watchdog)
            ctx["watchdog_ticks"] += 1
            if ctx["stopped_since"] is None:
                ctx["stopped_since"] = k
        elif ctx["stopped_since"] is not None:           # commands again: the stop was an outage
            ctx["stops"].append((ctx["stopped_since"], k))
            ctx["stopped_since"] = None
        new = world.move(v, omega, dt)
        ctx["path"] += math.hypot(new.x_m - pose.x_m, new.y_m - pose.y_m)
        ctx["clearance"] = min(ctx["clearance"], world.clearance_m())
        fwd_out += 0.5 * out.u_s * out.u_s * dt
        series["t_ns"].append(now_ns)
        series["fwd_out_j"].append(fwd_out)
        series["bwd_in_j"].append(state.energy_sent_j)
        series["force_s"].append(out.force_s)
        series["x_m"].append(new.x_m)
        series["y_m"].append(new.y_m)
        series["v_mps"].append(v)
        series["state"].append(int(out.guidance.state))
        series["sent"].append(out.wave_msg is not None)
        if tel is not None:
            tel.state(now_ns, int(out.guidance.state))
            tel.tick(now_ns, slave_values(out, state.omega_cmd_radps, pose, new, dt) | {
                "/robot/watchdog_stop": float(stopped),
                "/energy/slave/forward_out_j": fwd_out, "/energy/slave/backward_in_j": state.energy_sent_j,
                "/loop/slave_period_ms": _period_ms(loop)}, (new.x_m, new.y_m, new.phi_rad))
        hit = world.contact()
        if hit is not None:
            ctx.update(outcome="collided", reason="collision", collision={
                "time_s": round((k + 1) * dt, 6), "x_m": round(new.x_m, 4), "y_m": round(new.y_m, 4), "hit": hit})
            return False
        if math.hypot(new.x_m - spec.goal[0], new.y_m - spec.goal[1]) <= spec.goal[2]:
            ctx.update(outcome="reached_goal", reason="goal")
            return False
        if peer_wait.expired(link.peer_alive.is_set(), now):   # waited, stopped, for it to come back
            ctx.update(outcome="aborted", reason="master lost")
            return False
        if stop.event.is_set():
            ctx.update(outcome="aborted", reason="stopped")
            return False
        return k + 1 < max_ticks

    try:
        loop.run(step)
    finally:
        done.set()
    ticks = loop.stats()["ticks"]
    if ctx["stopped_since"] is not None:
        ctx["stops"].append((ctx["stopped_since"], ticks))
    stops_s = [(b - a) * dt for a, b in ctx["stops"]]
    report = {
        "role": "slave", "map": spec.name, "outcome": ctx["outcome"], "reason": ctx["reason"],
        "time_s": ticks * dt, "path_length_m": ctx["path"], "min_clearance_m": ctx["clearance"],
        "collision": ctx["collision"], "tally": {k: list(t.as_tuple()) for k, t in tally.items()},
        "rejected": {"m2s_wave": in_wave.rejected, "m2s_cmd": in_cmd.rejected},
        "watchdog_stopped_s": ctx["watchdog_ticks"] * dt, "loop": loop.stats(),
        "started_ns": started_ns, "first_cmd_sent_ns": ctx.get("first_cmd_ns"),
        "stops": {"count": len(stops_s), "longest_s": max(stops_s, default=0.0),
                  "at_s": [round(a * dt, 3) for a, _ in ctx["stops"]]},
        "passive_ticks": state.recon.passive_ticks, "series": series,
    }
    _write_report(report_path, report)
    return 1 if ctx["outcome"] == "aborted" else 0


def run_master(opts: SessionOptions, base_cfg: Config, link: Link, report_path: str | None, tel=None) -> int:
    """The operator side: runs until the slave has come and gone (or the time limit and a grace).

    Feedback watchdog: while no guidance has arrived for transport.watchdog_s the
    operator is blind (no force, no guidance), so the master holds its commands
    (the keepalive) and the slave's own watchdog stops the robot; it sends again
    with the first guidance that arrives. Without it, an s2m-only outage left the
    robot driving on blind commands until the Zenoh lease (3 s) ran out."""
    stop = Stop()
    cfg = apply_options(base_cfg, opts)
    band = band_of(cfg)
    rate = cfg.session.rate_hz
    dt = 1.0 / rate
    mp = MasterParams(cfg, dt, band, secrets.randbits(32), Autopilot(cfg.operator, cfg.wheel), exact_link=False,
                      refresh_ticks=int(round(cfg.transport.wave_refresh_s * rate)))
    if tel is not None:
        sys.setswitchinterval(0.0002)        # the telemetry thread gives the GIL back to the loop promptly
    state = master_initial(mp)
    started_ns = time.time_ns()
    peer_wait = PeerWait(cfg.transport.peer_timeout_s)
    if not _wait_for_peer(link, stop, "master", cfg.transport.peer_timeout_s):
        return 1
    in_wave, in_guide = Inbox.since(WaveMsg, started_ns), Inbox.since(GuideMsg, started_ns)
    tally = {"m2s_wave": StreamTally(), "m2s_cmd": StreamTally()}
    series: dict[str, list] = {"t_ns": [], "fwd_in_j": [], "bwd_out_j": [], "force_m": [], "sent": []}
    bwd_out = 0.0
    # the slave may start up to peer_timeout_s after us, and its time limit is the session's
    max_ticks = int(math.ceil((cfg.session.time_limit_s + cfg.transport.peer_timeout_s) * rate))
    reason = {"why": "time limit"}
    loop = FixedRateLoop(rate)
    watchdog_s = cfg.transport.watchdog_s
    blind = {"last_guide": time.monotonic(), "ticks": 0}

    t0_ns = time.time_ns()

    def step(k: int) -> bool:
        nonlocal state, bwd_out
        now_ns = t0_ns + int(round(k * 1e9 * dt))             # the tick's nominal time (see run_slave)
        wave_in = in_wave.take(link.drain("s2m/wave"))
        guide_in = in_guide.take(link.drain("s2m/guide"))
        now = time.monotonic()
        if guide_in is not None:
            blind["last_guide"] = now
        out, state = master_step(state, mp, wave_in, guide_in, now_ns)
        cmd_msg = out.cmd_msg
        if now - blind["last_guide"] > watchdog_s:            # blind: hold the commands (feedback watchdog)
            cmd_msg = None
            blind["ticks"] += 1
        tally["m2s_wave"].tick(out.wave_msg, _sender(link, "m2s/wave", "m2s_wave", tel, now_ns))
        tally["m2s_cmd"].tick(cmd_msg, _sender(link, "m2s/cmd", "m2s_cmd", tel, now_ns), coded=False)
        bwd_out += 0.5 * out.v_m * out.v_m * dt
        series["t_ns"].append(now_ns)
        series["fwd_in_j"].append(state.energy_sent_j)
        series["bwd_out_j"].append(bwd_out)
        series["force_m"].append(out.force_m)
        series["sent"].append(out.wave_msg is not None)
        if tel is not None:
            tel.tick(now_ns, master_values(out) | {
                "/energy/master/forward_in_j": state.energy_sent_j, "/energy/master/backward_out_j": bwd_out,
                "/loop/master_period_ms": _period_ms(loop)})
        if peer_wait.expired(link.peer_alive.is_set(), now):
            reason["why"] = "slave gone"
            return False
        if stop.event.is_set():
            reason["why"] = "stopped"
            return False
        return k + 1 < max_ticks

    loop.run(step)
    report = {"role": "master", "reason": reason["why"], "tally": {k: list(t.as_tuple()) for k, t in tally.items()},
              "time_s": loop.stats()["ticks"] * dt, "blind_s": blind["ticks"] * dt,
              "rejected": {"s2m_wave": in_wave.rejected, "s2m_guide": in_guide.rejected},
              "loop": loop.stats(), "passive_ticks": state.recon.passive_ticks, "series": series}
    _write_report(report_path, report)
    return 0


def load_report(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
