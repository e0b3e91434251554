"""The operator side's process: the master node on the wall clock at session.rate_hz, over
Zenoh, driven by the autopilot, a person at this terminal, or a recorded person.
`MasterRole.tick` is the loop's body (see telehaptic.drivers.slave_role)."""

from __future__ import annotations

import contextlib
import math
import secrets
import time
from typing import TYPE_CHECKING, Any

from telehaptic.chatter import LOG, Chatter, master_status, rtt_s
from telehaptic.common.config import Config
from telehaptic.common.inbox import FrameInbox
from telehaptic.common.maps import MapSpec
from telehaptic.common.outcome import NO_START, PEER_LOST, STOPPED
from telehaptic.common.ports import QUIT_STOPPED_MPS, taken_as_exact
from telehaptic.drivers.loop import LOOP_PRIORITY, FixedRateLoop
from telehaptic.drivers.nodes import TelemetryLink, master_values, tick_ns
from telehaptic.drivers.peers import (
    PeerWait,
    Presence,
    RoleLink,
    Stop,
    cannot_start,
    period_ms,
    print_notes,
    unstick,
    wait_for_peer,
    write_report,
)
from telehaptic.link.agreement import check_with_peer
from telehaptic.link.start import start_wait_s
from telehaptic.master.keys import InputTrack
from telehaptic.master.node import MasterNode, MasterTick
from telehaptic.master.operators import HandInput, make_operator
from telehaptic.person.inputs import PEOPLE, Replayer, console_for
from telehaptic.person.keyboard import Console, PanelView, write_track

if TYPE_CHECKING:
    from telehaptic.link.transport import Link as TransportLink
    from telehaptic.telemetry.handoff import Telemetry


def round_trip(inbox: FrameInbox) -> dict[str, float]:
    """The link's round trip as the echoes measure it, once measured (telemetry)."""
    rtt = rtt_s(inbox)
    return {} if rtt is None else {"/link/rtt_s": rtt}


class MasterRole:
    """The operator side's loop body (see SlaveRole)."""

    def __init__(
        self,
        cfg: Config,
        link: RoleLink,
        epoch: int,
        t0_ns: int,
        start_ns: int,
        tel: Telemetry | None = None,
        stop: Stop | None = None,
        handshake: bool = True,
    ) -> None:
        self.cfg, self.tel, self.stop = cfg, tel, stop
        self.now_ns = t0_ns
        self.link = TelemetryLink(link, tel, self) if tel is not None else link
        self.raw_link = link
        operator = make_operator(cfg.operator, cfg.wheel, cfg.robot, cfg.automaton.v_max_mps)
        self.node = MasterNode(cfg, epoch, operator, taken_as_exact(cfg, link.exact), start_ns, handshake)
        self.refused_since: float | None = None
        self.rate = cfg.session.rate_hz
        self.t0_ns = t0_ns
        self.start_wait_s = start_wait_s(cfg)  # cannot_start's, once: it is asked every tick
        # the slave may start up to the start's wait after us, and its time limit is the session's
        self.max_ticks = int(math.ceil((cfg.session.time_limit_s + self.start_wait_s) * self.rate))
        self.peer_wait = PeerWait(cfg.transport.peer_timeout_s)
        self.presence = Presence(cfg.transport.lease_ms / 1000.0, 1.0 + cfg.link.delay_s)
        self.reason = "time limit"
        self.ticks = 0
        self.loop: FixedRateLoop | None = None
        self.chat: Chatter | None = None  # what the role says (telehaptic.chatter); None in tests
        self.console: Console | Replayer | None = None  # a person at the keys, or a recorded one
        self.spec: MapSpec | None = None  # the map, for the person's panel (distance to the goal)
        self.quit_at_s: float | None = None
        self.track = InputTrack()  # the person's input as it came (--record-input)

    def tick(self, k: int) -> bool:
        now_ns = self.now_ns = self.t0_ns + tick_ns(k, self.rate)
        hand = None if self.console is None else self.console.hand(k / self.rate)
        if hand is not None:
            self.track = self.track.then(k, hand)
        out = self.node.tick(now_ns, self.link, hand)
        self.ticks = k + 1
        if self.console is not None and self._person(k, out, hand):
            return False
        print_notes("master", self.node.inbox.notes)
        unstick(self.raw_link, self.node.inbox, now_ns)
        if self.chat is not None:
            self.chat.tick(k, self.node.inbox, lambda t_s: master_status(out.step.force_m, self.node.inbox))
        if self.tel is not None:
            self.tel.tick(
                now_ns,
                master_values(self.node, out, hand)
                | {"/loop/master_period_ms": period_ms(self.loop, self.node.params.dt_s)}
                | round_trip(self.node.inbox),
                believed=out.step.believed_pose,
            )
        ended = self.raw_link.peer_ended()
        if ended is not None:
            self.reason = f"slave ended ({ended})"
            return False
        now = time.monotonic()
        if self._refused(now):
            return False
        if self.peer_wait.expired(
            self.presence.present(self.raw_link.peer_present(), self.node.inbox.accepted, now), now
        ):
            self.reason = PEER_LOST["master"]
            return False
        if self.stop is not None and self.stop.event.is_set():
            self.reason = STOPPED
            return False
        if cannot_start("master", self.node.inbox, self.ticks, self.rate, self.start_wait_s):
            self.reason = NO_START
            return False
        return k + 1 < self.max_ticks

    def _person(self, k: int, out: MasterTick, hand: HandInput | None) -> bool:
        """A person at the keys: the panel, and q. Quitting lets go of the wheel (the command
        says so: the robot stops on its side); once the wheel is at rest the slave is told, and
        it ends the session (a forged quit moves nothing: the slave takes it only while the
        robot stands). True when the slave did not answer within a few round trips."""
        assert self.console is not None
        t_s = k / self.rate
        self.console.show(lambda: self._panel_view(t_s, out, hand), t_s)
        if self.console.quitting and self.quit_at_s is None and abs(out.step.xdot_m) < QUIT_STOPPED_MPS:
            self.raw_link.announce_end("quit")
            self.quit_at_s = t_s
        if self.quit_at_s is not None and t_s - self.quit_at_s > 3.0 + 4.0 * self.cfg.link.delay_s:
            self.reason = "quit (the slave did not answer)"
            return True
        return False

    def _panel_view(self, t_s: float, out: MasterTick, hand: HandInput | None) -> PanelView:
        """What the person's panel shows (drawn a few times a second, built only then): the
        robot where the newest guidance puts it, the round trip the echoes measure."""
        guide = self.node.state.guide
        where = None if guide is None else (guide.x_m, guide.y_m)
        goal = None if self.spec is None else (self.spec.goal[0], self.spec.goal[1])
        return PanelView.of(
            self.cfg,
            t_s,
            out.step.force_m,
            out.step.xdot_m,
            None if guide is None else guide.state,
            where,
            goal,
            rtt_s(self.node.inbox),
            (self.node.outbox.frame_bytes, self.node.inbox.accepted_bytes),
            hand,
            "" if self.quit_at_s is None else "quitting: the robot has stopped; ending the session",
        )

    def _refused(self, now: float) -> bool:
        """The slave has said, for a lease, that it accepts another master: this one ends."""
        if not self.node.refused():
            self.refused_since = None
            return False
        if self.refused_since is None:
            self.refused_since = now
        if now - self.refused_since <= self.cfg.transport.lease_ms / 1000.0:
            return False
        named = self.node.inbox.heard_accepts
        self.reason = "refused: the slave accepts another master"
        LOG.warning(f"refused: the slave accepts another master (epoch {named:#010x})")
        return True

    def report(self) -> dict[str, Any]:
        rep = self._report()
        rep["frames"]["rejected"] += getattr(self.raw_link, "oversized", 0)  # dropped at the drain
        return rep

    def _report(self) -> dict[str, Any]:
        return {
            "role": "master",
            "reason": self.reason,
            "time_s": self.ticks * self.node.params.dt_s,
            "loop": self.loop.stats() if self.loop is not None else {},
            "full_drains": getattr(self.raw_link, "full_drains", 0),
            "reopened": getattr(self.raw_link, "reopened", 0),
            "resubscribed": getattr(self.raw_link, "resubscribed", 0),
            "redeclared": getattr(self.raw_link, "redeclared", 0),
            **self.node.report(),
        }


def run_master(
    cfg: Config,
    link: TransportLink,
    report_path: str | None,
    tel: Telemetry | None = None,
    spec: MapSpec | None = None,
    replay: InputTrack | None = None,
    record_input: str | None = None,
) -> int:
    """The operator side, on `cfg`: runs until the slave ends its session (exit 0), or is gone
    for peer_timeout_s (exit 1), or the time limit. With operator.kind "keyboard" or "gamepad"
    a person drives it from this process's terminal; with `replay` (master.keys.InputTrack) a
    recorded person does; `record_input`: where the person's input is written at the end."""
    stop = Stop()
    started_ns = time.time_ns()
    wait_s = start_wait_s(cfg)
    if not wait_for_peer(link, stop, "master", wait_s):
        return 1
    check_with_peer(link, "master", wait_s)
    LOG.info("the slave is here and agrees; the operator takes the wheel")
    role = MasterRole(cfg, link, secrets.randbits(32), time.time_ns(), started_ns, tel, stop)
    role.loop = FixedRateLoop(cfg.session.rate_hz, LOOP_PRIORITY)
    role.chat = Chatter("master", cfg.session.rate_hz)
    role.spec = spec
    if cfg.operator.kind in PEOPLE:
        role.console = console_for(cfg.operator.kind, cfg.operator.deadman_s)
    elif replay is not None:
        role.console = Replayer(replay, cfg.session.rate_hz)
    with role.console if role.console is not None else contextlib.nullcontext():
        role.loop.run(role.tick)
    if record_input is not None:
        write_track(record_input, role.track)
    report = role.report()
    write_report(report_path, report)  # before the recording's end, which may take a while
    if tel is not None:
        report["telemetry"] = tel.close().as_dict()
        write_report(report_path, report)
    # exit 1 when the session did not end on the slave's word: refused, never started, or the
    # slave gone (docs/contract.md "Exit codes")
    failed = role.reason.startswith(("refused", "quit (")) or role.reason in (NO_START, PEER_LOST["master"])
    (LOG.warning if failed else LOG.info)(f"session ended: {role.reason} after {role.ticks / role.rate:.1f} s")
    return 1 if failed else 0
