"""The distributed drivers: the slave and master processes run their node on the
wall clock at session.rate_hz, over Zenoh (telehaptic.link.transport).

Each role's tick is a method (`SlaveRole.tick`, `MasterRole.tick`) that a
fixed-rate loop calls; every control decision is the node's, the same code
the simulated driver runs (the parity test drives these classes over an
in-process link). Each role writes a report (JSON) that `telehaptic run`
merges into the run summary.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from telehaptic.chatter import LOG, PEER_OF, Chatter, master_status, rtt_s, slave_status
from telehaptic.common.config import Config, check_session_name
from telehaptic.common.errors import ConfigError
from telehaptic.common.maps import MapSpec
from telehaptic.common.ports import taken_as_exact, unheard_s
from telehaptic.drivers.loop import FixedRateLoop
from telehaptic.drivers.nodes import TelemetryLink, master_values, robot_tick, slave_values, tick_ns
from telehaptic.link.agreement import check_with_peer
from telehaptic.link.start import open_timeout_for, start_wait_s
from telehaptic.master.keys import InputTrack
from telehaptic.master.node import MasterNode
from telehaptic.master.operators import make_operator
from telehaptic.results.summary import slave_side
from telehaptic.session import SessionOptions, session_record
from telehaptic.slave.node import SlaveNode
from telehaptic.slave.plant import Plant, SessionRngs
from telehaptic.slave.step import Perception, perceive


class Stop:
    """Set by SIGTERM/SIGINT: the loop ends at the next tick and the report is written."""

    def __init__(self) -> None:
        self.event = threading.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: self.event.set())


def _write_report(path: str | None, report: dict[str, Any]) -> None:
    if path:
        from telehaptic.files import write_atomically

        write_atomically(path, json.dumps(report) + "\n")


def _wait_for_peer(link: Any, stop: Stop, role: str, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not link.peer_seen.wait(0.1):
        _unstick(link)
        if stop.event.is_set() or time.monotonic() > deadline:
            LOG.warning(
                f"no {'master' if role == 'slave' else 'slave'} appeared within "
                f"{timeout_s:g} s on session '{link.session_id}'",
            )
            return False
    return True


class Presence:
    """Whether the peer is there: its liveliness token and its own frames together (a
    stranger holding `alive/master` would hide a killed master, and the slave run to its time
    limit). Once a frame has been accepted, a peer unheard for `silence_s` (the
    Zenoh lease: its frames come every heartbeat, or wave refresh, when it is alive) is
    gone, whatever the liveliness says. A peer whose token went is gone at once (a killed
    process; what the link still held for it arrives within `grace_s`), and back once its
    frames have gone on for longer than that: a Zenoh session opened again
    (telehaptic.link.transport.Link.unstick) whose new token's declaration was lost on a
    reordering link (two of ten UDP sessions ended "slave gone" without it)."""

    def __init__(self, silence_s: float, grace_s: float = 1.0) -> None:
        self.silence_s, self.grace_s = silence_s, grace_s
        self.accepted = 0
        self.heard_at: float | None = None
        self.alive = False
        self.gone_at: float | None = None  # when the token last went

    def present(self, alive: bool, accepted: int, now: float) -> bool:
        if accepted != self.accepted:
            self.accepted, self.heard_at = accepted, now
        if self.alive and not alive:
            self.gone_at = now
        self.alive = alive
        if self.heard_at is None:
            return alive
        back = self.gone_at is not None and self.heard_at - self.gone_at > self.grace_s
        return now - self.heard_at <= self.silence_s and (alive or back)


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


REOPEN_WHY = {
    "start": "no frame of the {peer} accepted yet",
    "quiet": "no frame of the {peer} accepted for a while",
    "unheard": "the {peer} has not heard this side for a while (its echoes)",
}


def _unstick(link: Any, inbox: Any = None, now_ns: int = 0) -> None:
    """A new Zenoh session when the start, or over UDP a direction, is stuck
    (telehaptic.link.transport.Link.unstick); `inbox`: the peer's frames accepted so far.
    Only the dialling side ever opens one; over UDP both subscribe to the peer's frames
    again when they have been quiet (Link.resubscribe), and declare their own again when
    no subscription of the peer matches them (Link.rematch)."""
    unstick = getattr(link, "unstick", None)  # an in-process link (tests) has none
    if unstick is None:
        return
    if inbox is not None:  # either side, over UDP: a subscription lost (Link.resubscribe)
        quiet_s = None if inbox.last_accepted_ns is None else (now_ns - inbox.last_accepted_ns) / 1e9
        if link.resubscribe(time.monotonic(), quiet_s):
            LOG.info(f"no frame of the {PEER_OF[link.role]} accepted lately: subscribing to its frames again")
    if link.rematch(time.monotonic()):  # either side, over UDP: the peer's subscription unknown
        LOG.info(f"no subscription of the {PEER_OF[link.role]} matches our frames: declaring them again")
    if not link.connect:
        return
    if inbox is None or inbox.last_accepted_ns is None:
        why = unstick(time.monotonic(), False)
    else:
        why = unstick(time.monotonic(), True, (now_ns - inbox.last_accepted_ns) / 1e9, unheard_s(inbox, now_ns))
    if why is not None:
        reason = REOPEN_WHY[why].format(peer=PEER_OF[link.role])
        LOG.info(f"{reason}: opening the Zenoh session again (a new transport)")


def cannot_start(role: str, inbox: Any, ticks: int, rate_hz: float, timeout_s: float) -> bool:
    """A session that has run `ticks` without accepting one frame of its peer for timeout_s
    cannot start (rather than sit silent to its time limit): one line why."""
    if inbox.accepted or ticks < timeout_s * rate_hz:
        return False
    peer = PEER_OF[role]
    if inbox.heard is None:
        why = f"no frame of the {peer} arrived in {timeout_s:g} s (its liveliness is there)"
    elif inbox.clock() is not None:
        why = f"every frame of the {peer} arrived older than transport.max_age_s ({inbox.old} in {timeout_s:g} s)"
    else:
        why = f"no handshake with the {peer} in {timeout_s:g} s: its frames arrive, ours do not reach it"
    LOG.warning(f"cannot start: {why}")
    return True


def _print_notes(role: str, notes: list[str]) -> None:
    """The node's lines (a clock skew, stale frames, a second peer) to this role's log."""
    while notes:
        LOG.warning(notes.pop(0))


def _round_trip(inbox: Any) -> dict[str, float]:
    """The link's round trip as the echoes measure it, once measured (telemetry)."""
    rtt = rtt_s(inbox)
    return {} if rtt is None else {"/link/rtt_s": rtt}


def _period_ms(loop: FixedRateLoop | None, dt_s: float) -> float:
    s = loop.starts_ns if loop is not None else []
    return (s[-1] - s[-2]) / 1e6 if len(s) > 1 else dt_s * 1e3


class SlaveRole:
    """The robot side's loop body. `link` also tells whether the master is present
    (`peer_present()`); `t0_ns` is the session clock's zero (the wall clock's, in a
    process)."""

    def __init__(
        self,
        cfg: Config,
        opts: SessionOptions,
        spec: MapSpec,
        link: Any,
        epoch: int,
        t0_ns: int,
        start_ns: int,
        tel: Any = None,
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
        self.reason = "time limit"
        self.aborted = False
        self.ticks = 0
        self.loop: FixedRateLoop | None = None
        self.perception: Perception | None = None  # the newest from the perception thread
        self._taken: Perception | None = None
        self.chat: Chatter | None = None  # what the role says (telehaptic.chatter); None in tests

    def tick(self, k: int) -> bool:
        """Tick k; False when the session is over."""
        node = self.node
        now_ns = self.now_ns = self.t0_ns + tick_ns(k, self.rate)
        present = self.presence.present(self.raw_link.peer_present(), node.inbox.accepted, time.monotonic())
        # perception every tick is inline (as in `sim`); slower, it is the thread's newest
        inline = self.cfg.session.perception_divider == 1
        fresh = None
        if not inline and self.perception is not self._taken:
            fresh = self._taken = self.perception
        out, pose, ended = robot_tick(
            node, self.plant, self.link, k, now_ns, inline, self.rng_sonar, fresh, present, self.tel
        )
        self.ticks = k + 1
        _print_notes("slave", node.inbox.notes)
        _unstick(self.raw_link, node.inbox, now_ns)
        if self.chat is not None:
            g, now_pose, goal, v = out.step.guidance, self.plant.pose, self.spec.goal, out.v_mps
            self.chat.tick(k, node.inbox, lambda t_s: slave_status(t_s, g.state, now_pose, goal, v, node.inbox))
        if self.tel is not None:
            new = self.plant.pose
            self.tel.state(now_ns, int(out.step.guidance.state))
            self.tel.tick(
                now_ns,
                slave_values(node, out, pose, new) | {"/loop/slave_period_ms": _period_ms(self.loop, node.params.dt_s)},
                (new.x_m, new.y_m, new.phi_rad),
            )
        if ended:
            self.reason = {"collided": "collision", "reached_goal": "goal"}[self.plant.outcome]
            return False
        if self.raw_link.peer_ended() == "quit" and abs(out.v_mps) < QUIT_STOPPED_MPS:
            self.plant.outcome, self.reason = "aborted", "quit"  # the person quit: a session that ended
            return False
        if self.peer_wait.expired(present, time.monotonic()):  # waited, stopped, for it to come back
            return self._abort("master lost")
        if cannot_start("slave", node.inbox, self.ticks, self.rate, self.start_wait_s):
            return self._abort("no start")
        if self.stop is not None and self.stop.event.is_set():
            return self._abort("stopped")
        return k + 1 < self.max_ticks

    def _abort(self, reason: str) -> bool:
        self.plant.outcome, self.reason, self.aborted = "aborted", reason, True
        return False

    def perceive_loop(self, done: threading.Event) -> None:
        """Perception slower than the wave loop, on its own thread at its own rate, so
        that its ~0.5 ms does not delay the haptic ticks; the loop takes the newest."""
        node = self.node
        prev, grid = node.state.guidance, node.state.vfh

        def pstep(_: int) -> bool:
            nonlocal prev, grid
            pose = self.plant.pose
            speed = node.state.speed_mps
            ranges = self.plant.world.sense(self.rng_sonar)
            p = perceive(prev, grid, speed, node.params, pose, ranges)
            prev, grid = p.guidance, p.vfh_state
            self.perception = p
            if self.tel is not None:
                self.tel.perception(time.time_ns(), pose, ranges, speed, p.guidance, p.vfh_result, p.vfh_state)
            return not done.is_set()

        FixedRateLoop(self.rate / self.cfg.session.perception_divider).run(pstep)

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


class MasterRole:
    """The operator side's loop body (see SlaveRole)."""

    def __init__(
        self,
        cfg: Config,
        link: Any,
        epoch: int,
        t0_ns: int,
        start_ns: int,
        tel: Any = None,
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
        self.console: Any = None  # a person at the keys (telehaptic.person.keyboard.Console)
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
        _print_notes("master", self.node.inbox.notes)
        _unstick(self.raw_link, self.node.inbox, now_ns)
        if self.chat is not None:
            self.chat.tick(k, self.node.inbox, lambda t_s: master_status(out.step.force_m, self.node.inbox))
        if self.tel is not None:
            self.tel.tick(
                now_ns,
                master_values(self.node, out, hand)
                | {"/loop/master_period_ms": _period_ms(self.loop, self.node.params.dt_s)}
                | _round_trip(self.node.inbox),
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
            self.reason = "slave gone"
            return False
        if self.stop is not None and self.stop.event.is_set():
            self.reason = "stopped"
            return False
        if cannot_start("master", self.node.inbox, self.ticks, self.rate, self.start_wait_s):
            self.reason = "no start"
            return False
        return k + 1 < self.max_ticks

    def _person(self, k: int, out: Any, hand: Any) -> bool:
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

    def _panel_view(self, t_s: float, out: Any, hand: Any) -> Any:
        """What the person's panel shows (drawn a few times a second, built only then)."""
        from telehaptic.person.keyboard import PanelView, full_push_n, state_label

        guide = self.node.state.guide
        if self.spec is not None and guide is not None:
            goal = math.hypot(self.spec.goal[0] - guide.x_m, self.spec.goal[1] - guide.y_m)
        else:
            goal = float("nan")
        per_s = 1.0 / t_s if t_s > 0 else 0.0
        return PanelView(
            t_s=t_s,
            force_m_n=out.step.force_m,
            full_scale_n=full_push_n(self.cfg),
            speed_mps=out.step.xdot_m,
            state=state_label(None if guide is None else guide.state),
            to_goal_m=goal,
            rtt_s=rtt_s(self.node.inbox),
            m2s_bps=self.node.outbox.frame_bytes * per_s,
            s2m_bps=self.node.inbox.accepted_bytes * per_s,
            hand=hand,
            note="" if self.quit_at_s is None else "quitting: the robot has stopped; ending the session",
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


def run_slave(
    opts: SessionOptions,
    cfg: Config,
    spec: MapSpec,
    link: Any,
    report_path: str | None,
    tel: Any = None,
    progress_file: str | None = None,
    transport: str = "tcp",
) -> int:
    """The robot side, on `cfg` (already layered: telehaptic.session.session_from_args).
    Exit 0 when the session ended (goal, collision or time limit), 1 when the master was
    lost or never came. `tel` (a telemetry.Telemetry) logs the session; `progress_file`
    gets the robot's state once a second (`run` shows it on a terminal)."""
    stop = Stop()
    started_ns = time.time_ns()  # nothing sent before this process started is acted on
    wait_s = start_wait_s(cfg)
    if not _wait_for_peer(link, stop, "slave", wait_s):
        return 1
    check_with_peer(link, "slave", wait_s)
    LOG.info("the master is here and agrees; the robot waits for its first frames")
    role = SlaveRole(cfg, opts, spec, link, secrets.randbits(32), time.time_ns(), started_ns, tel, stop)
    role.loop = FixedRateLoop(cfg.session.rate_hz)
    role.chat = Chatter("slave", cfg.session.rate_hz, progress_file)
    done = threading.Event()
    if cfg.session.perception_divider > 1:
        sys.setswitchinterval(0.0002)  # let the wave loop take the GIL back promptly
        threading.Thread(target=role.perceive_loop, args=(done,), name="perception", daemon=True).start()
    try:
        role.loop.run(role.tick)
    finally:
        done.set()
    if not role.aborted:
        link.announce_end(role.reason)
    report = role.report()
    report["session"] = session_record(cfg, opts, transport)  # what `telehaptic report` names it by
    _write_report(report_path, report)
    said = {
        "goal": "the robot reached the goal",
        "collision": "the robot collided",
        "time limit": "time limit",
        "quit": "the operator quit, the robot stopped",
    }
    ended = f"session ended: {said.get(role.reason, role.reason)} after {role.ticks / role.rate:.1f} s"
    (LOG.warning if role.aborted else LOG.info)(f"{ended}, {report.get('path_length_m', 0.0):.1f} m driven")
    return 1 if role.aborted else 0


def run_master(
    cfg: Config,
    link: Any,
    report_path: str | None,
    tel: Any = None,
    spec: MapSpec | None = None,
    replay: Any = None,
    record_input: str | None = None,
) -> int:
    """The operator side, on `cfg`: runs until the slave ends its session (exit 0), or is gone
    for peer_timeout_s (exit 1), or the time limit. With operator.kind "keyboard" or "gamepad"
    a person drives it from this process's terminal; with `replay` (master.keys.InputTrack) a
    recorded person does; `record_input`: where the person's input is written at the end."""
    stop = Stop()
    if tel is not None:
        sys.setswitchinterval(0.0002)  # the telemetry thread gives the GIL back to the loop promptly
    started_ns = time.time_ns()
    wait_s = start_wait_s(cfg)
    if not _wait_for_peer(link, stop, "master", wait_s):
        return 1
    check_with_peer(link, "master", wait_s)
    LOG.info("the slave is here and agrees; the operator takes the wheel")
    role = MasterRole(cfg, link, secrets.randbits(32), time.time_ns(), started_ns, tel, stop)
    role.loop = FixedRateLoop(cfg.session.rate_hz)
    role.chat = Chatter("master", cfg.session.rate_hz)
    role.spec = spec
    from telehaptic.person.inputs import PEOPLE, Replayer, console_for

    if cfg.operator.kind in PEOPLE:
        role.console = console_for(cfg.operator.kind, cfg.operator.deadman_s)
    elif replay is not None:
        role.console = Replayer(replay, cfg.session.rate_hz)
    with role.console if role.console is not None else contextlib.nullcontext():
        role.loop.run(role.tick)
    if record_input is not None:
        from telehaptic.person.keyboard import write_track

        write_track(record_input, role.track)
    _write_report(report_path, role.report())
    # exit 1 when the session did not end on the slave's word: refused, never started, or the
    # slave gone (docs/contract.md "Exit codes")
    failed = role.reason.startswith(("refused", "quit (")) or role.reason in ("no start", "slave gone")
    (LOG.warning if failed else LOG.info)(f"session ended: {role.reason} after {role.ticks / role.rate:.1f} s")
    return 1 if failed else 0


QUIT_STOPPED_MPS = 0.02  # a person's quit is sent, and taken, only with the robot this slow


# --- the role processes (`telehaptic slave|master`) ------------------------------------


def run_role(role: str, args: Any) -> int:
    from telehaptic import chatter
    from telehaptic.link.agreement import announcement, encode_announcement
    from telehaptic.link.endpoints import parse_endpoint
    from telehaptic.link.transport import Link  # loads Zenoh: only in a role process
    from telehaptic.session import session_from_args

    chatter.setup(role, getattr(args, "verbose", 0) - getattr(args, "quiet", 0))
    if getattr(args, "loss", None) is not None:  # a role drops nothing: refused, not ignored
        raise ConfigError(f"--loss: a {role} drops nothing; the link does (telehaptic netem --loss P, or the network)")
    replay = None
    if role == "master":
        from telehaptic.person.inputs import check_terminal, input_options, replay_of

        input_options(args)
    cfg, opts, spec = session_from_args(args, distributed=True)
    if role == "master":
        check_terminal(cfg.operator.kind)
        replay = replay_of(cfg.operator.kind, args)
    t = cfg.transport
    listen = list(args.listen) or list(t.listen)
    connect = list(args.connect) or list(t.connect)
    if not listen and not connect:
        raise ConfigError(f"{role}: no endpoint: give --listen EP or --connect EP (or transport.listen/connect)")
    protos = [parse_endpoint(ep, ("tcp", "udp", "tls"))[0] for ep in listen + connect]
    transport = protos[0]  # what the report names the session's transport
    for ep, proto in zip(listen + connect, protos, strict=True):
        if (proto == "tls") != cfg.security.tls:
            raise ConfigError(
                f"endpoint {ep}: security.tls is {'on' if cfg.security.tls else 'off'}, so use "
                f"{'tls' if cfg.security.tls else 'tcp or udp'}/HOST:PORT"
            )
    session = args.session if args.session is not None else t.session
    check_session_name(session, "--session")
    tel = _role_telemetry(role, args, cfg, opts, spec, session)
    if os.environ.get("RUST_LOG"):  # Zenoh's own log, to the role's stderr (its .log under `run`)
        import zenoh

        zenoh.try_init_log_from_env()
    hello = encode_announcement(announcement(cfg, spec, role, session))
    open_ms = open_timeout_for(cfg.link.delay_s, cfg.link.jitter_ms / 1000.0)
    link = Link(session, role, listen, connect, t, cfg.security, hello=hello, open_timeout_ms=open_ms)
    where = ", ".join([*(f"listening on {ep}" for ep in listen), *(f"dialling {ep}" for ep in connect)])
    LOG.info(f"{where}: session '{session}', {spec.name}, {opts.algorithm}, waiting for the {PEER_OF[role]}")
    link.start_timeout_s = 3.0 + 6.0 * cfg.link.delay_s  # the handshakes' round trips, with room
    link.rematch_after_s = 1.0 + 2.0 * cfg.link.delay_s  # an interest's answer: a round trip, with room
    try:
        if role == "slave":
            progress = getattr(args, "progress_file", None)
            return run_slave(opts, cfg, spec, link, args.report, tel, progress, transport)
        return run_master(cfg, link, args.report, tel, spec, replay, getattr(args, "record_input", None))
    finally:
        link.close()
        if tel is not None:
            tel.close()
        # The role's work is done (report written, link and recording closed). A SIGTERM
        # from now on (`run`, or a test, stopping a master that heard the slave's end) asks
        # for what is under way: ignored, it cannot kill the interpreter as it shuts down
        # (Python resets its own handlers to the default then), and the exit status stays 0.
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, signal.SIG_IGN)


def _role_telemetry(role: str, args: Any, cfg, opts, spec, session: str):
    """The role's part of the session recording: --rrd FILE and/or --viewer ADDR, on the
    wall clock, with a recording id both roles share (default: from the session id)."""
    from telehaptic.telemetry.viewer import check_reachable, parse_viewer_address

    if args.viewer == "spawn":
        raise ConfigError(f"{role}: --viewer needs the address of a running viewer (HOST:PORT)")
    url = check_reachable(parse_viewer_address(args.viewer), role) if args.viewer else None
    if not args.rrd and url is None:
        return None
    from telehaptic.telemetry.recorder import WALL_TIME, Sinks, Telemetry  # loads Rerun: only when needed

    sinks = Sinks(Path(args.rrd) if args.rrd else None, url)
    rid = args.recording_id or f"telehaptic-{session}"
    return Telemetry(sinks, rid, role, cfg, spec, WALL_TIME, opts.algorithm, with_map=(role == "slave"))
