"""The robot side's process: the slave node on the wall clock at session.rate_hz, over
Zenoh (telehaptic.link.transport), perceiving every `session.perception_divider` ticks in
the tick itself, as the simulated driver does. `SlaveRole.tick` is the loop's body: every
control decision is the node's, the code the simulated driver runs (the parity test drives
this class over an in-process link)."""

from __future__ import annotations

import math
import secrets
import time
from typing import TYPE_CHECKING, Any

from telehaptic.chatter import LOG, Chatter, slave_status
from telehaptic.common.config import Config
from telehaptic.common.maps import MapSpec
from telehaptic.common.outcome import ABORTED, END_REASON, NO_START, PEER_LOST, QUIT_REASONS, STOPPED, TIMED_OUT
from telehaptic.common.ports import QUIT_STOPPED_MPS, taken_as_exact
from telehaptic.drivers.loop import LOOP_PRIORITY, FixedRateLoop
from telehaptic.drivers.nodes import TelemetryLink, robot_tick, slave_values, tick_ns
from telehaptic.drivers.peers import (
    PeerWait,
    Presence,
    RoleLink,
    Stop,
    cannot_start,
    period_ms,
    print_notes,
    tell_the_end,
    unstick,
    wait_for_peer,
    write_report,
)
from telehaptic.link.agreement import check_with_peer
from telehaptic.link.start import start_wait_s
from telehaptic.results.summary import slave_side
from telehaptic.session import SessionOptions, session_record
from telehaptic.slave.fast import perception_notice
from telehaptic.slave.node import SlaveNode
from telehaptic.slave.plant import Plant, SessionRngs

if TYPE_CHECKING:
    from telehaptic.link.transport import Link as TransportLink
    from telehaptic.telemetry.handoff import Telemetry


class SlaveRole:
    """The robot side's loop body. `link` also tells whether the master is present
    (`peer_present()`); `t0_ns` is the session clock's zero (the wall clock's, in a
    process)."""

    def __init__(
        self,
        cfg: Config,
        opts: SessionOptions,
        spec: MapSpec,
        link: RoleLink,
        epoch: int,
        t0_ns: int,
        start_ns: int,
        tel: Telemetry | None = None,
        stop: Stop | None = None,
        handshake: bool = True,
    ) -> None:
        self.cfg, self.spec, self.tel, self.stop = cfg, spec, tel, stop
        self.now_ns = t0_ns
        self.link = TelemetryLink(link, tel, self) if tel is not None else link
        self.raw_link = link
        rngs = SessionRngs.of(opts.seed)
        self.rng_sonar = rngs.sonar
        self.plant = Plant(spec, cfg, rngs.start)
        # A real link may lose or bunch samples: the node credits nothing it cannot prove.
        exact = taken_as_exact(cfg, link.exact)
        self.node = SlaveNode(cfg, opts.algorithm, spec.goal, spec.size_m, epoch, exact, start_ns, handshake)
        self.rate = cfg.session.rate_hz
        self.t0_ns = t0_ns
        self.max_ticks = int(math.ceil(cfg.session.time_limit_s * self.rate))
        self.peer_wait = PeerWait(cfg.transport.peer_timeout_s)
        self.start_wait_s = start_wait_s(cfg)  # cannot_start's, once: it is asked every tick
        self.presence = Presence(cfg.transport.lease_ms / 1000.0, 1.0 + cfg.link.delay_s)
        self.reason = END_REASON[TIMED_OUT]
        self.aborted = False
        self.ticks = 0
        self.loop: FixedRateLoop | None = None
        self.chat: Chatter | None = None  # what the role says (telehaptic.chatter); None in tests

    def tick(self, k: int) -> bool:
        """Tick k; False when the session is over."""
        node = self.node
        now_ns = self.now_ns = self.t0_ns + tick_ns(k, self.rate)
        present = self.presence.present(self.raw_link.peer_present(), node.inbox.accepted, time.monotonic())
        # perception in the tick, every perception_divider ticks (as in `sim`): no clock of its own
        sense = k % self.cfg.session.perception_divider == 0
        out, pose, ended = robot_tick(
            node, self.plant, self.link, k, now_ns, sense, self.rng_sonar, None, present, self.tel
        )
        self.ticks = k + 1
        print_notes("slave", node.inbox.notes)
        unstick(self.raw_link, node.inbox, now_ns)
        if self.chat is not None:
            g, now_pose, goal, v = out.step.guidance, self.plant.pose, self.spec.goal, out.v_mps
            self.chat.tick(k, node.inbox, lambda t_s: slave_status(t_s, g.state, now_pose, goal, v, node.inbox))
        if self.tel is not None:
            new = self.plant.pose
            self.tel.state(now_ns, int(out.step.guidance.state))
            self.tel.tick(
                now_ns,
                slave_values(node, out, pose, new) | {"/loop/slave_period_ms": period_ms(self.loop, node.params.dt_s)},
                (new.x_m, new.y_m, new.phi_rad),
            )
        if ended:
            self.reason = END_REASON[self.plant.outcome]
            return False
        if self.raw_link.peer_ended() in QUIT_REASONS and abs(out.v_mps) < QUIT_STOPPED_MPS:
            self.plant.outcome, self.reason = ABORTED, END_REASON[ABORTED]  # the person quit: a session that ended
            return False
        if self.peer_wait.expired(present, time.monotonic()):  # waited, stopped, for it to come back
            return self._abort(PEER_LOST["slave"])
        if cannot_start("slave", node.inbox, self.ticks, self.rate, self.start_wait_s):
            return self._abort(NO_START)
        if self.stop is not None and self.stop.event.is_set():
            return self._abort(STOPPED)
        return k + 1 < self.max_ticks

    def _abort(self, reason: str) -> bool:
        self.plant.outcome, self.reason, self.aborted = ABORTED, reason, True
        return False

    def report(self) -> dict[str, Any]:
        rep = slave_side(self.node, self.plant, self.spec.name, self.ticks * self.node.params.dt_s)
        rep["reason"] = self.reason
        rep["loop"] = self.loop.stats() if self.loop is not None else {}
        rep["t0_ns"] = self.t0_ns  # the session clock's zero (stops are after it)
        rep["started_ns"] = self.node.start_ns
        rep["full_drains"] = getattr(self.raw_link, "full_drains", 0)
        rep["frames"]["rejected"] += getattr(self.raw_link, "oversized", 0)  # dropped at the drain
        rep["reopened"] = getattr(self.raw_link, "reopened", 0)
        rep["resubscribed"] = getattr(self.raw_link, "resubscribed", 0)
        rep["redeclared"] = getattr(self.raw_link, "redeclared", 0)
        return rep


def run_slave(
    opts: SessionOptions,
    cfg: Config,
    spec: MapSpec,
    link: TransportLink,
    report_path: str | None,
    tel: Telemetry | None = None,
    progress_file: str | None = None,
    transport: str = "tcp",
) -> int:
    """The robot side, on `cfg` (already layered: telehaptic.session.session_from_args).
    Exit 0 when the session ended (goal, collision or time limit), 1 when the master was
    lost or never came. `tel` (a telemetry.Telemetry) logs the session; `progress_file`
    gets the robot's state once a second (`run` shows it on a terminal)."""
    stop = Stop()
    started_ns = time.time_ns()  # nothing sent before this process started is acted on
    if (slower := perception_notice()) is not None:
        LOG.warning(slower)
    wait_s = start_wait_s(cfg)
    if not wait_for_peer(link, stop, "slave", wait_s):
        return 1
    check_with_peer(link, "slave", wait_s)
    LOG.info("the master is here and agrees; the robot waits for its first frames")
    role = SlaveRole(cfg, opts, spec, link, secrets.randbits(32), time.time_ns(), started_ns, tel, stop)
    role.loop = FixedRateLoop(cfg.session.rate_hz, LOOP_PRIORITY)
    role.chat = Chatter("slave", cfg.session.rate_hz, progress_file)
    role.loop.run(role.tick)
    if not role.aborted:
        tell_the_end(link, role.reason)
    report = role.report()
    # what `telehaptic report` names it by
    report["session"] = session_record(cfg, opts, transport, link.security_kind, link.protocol)
    write_report(report_path, report)  # before the recording's end, which may take a while
    if tel is not None:
        report["telemetry"] = tel.close().as_dict()
        write_report(report_path, report)
    said = {
        "goal": "the robot reached the goal",
        "collision": "the robot collided",
        "time limit": "time limit",
        "quit": "the operator quit, the robot stopped",
    }
    ended = f"session ended: {said.get(role.reason, role.reason)} after {role.ticks / role.rate:.1f} s"
    (LOG.warning if role.aborted else LOG.info)(f"{ended}, {report.get('path_length_m', 0.0):.1f} m driven")
    return 1 if role.aborted else 0
