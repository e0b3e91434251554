"""The simulated driver: both nodes and the link in one process, on virtual time.

Tick k (t = k dt): the link's clock is set (and its fault schedule applied);
the robot side senses (every `perception_divider` ticks), runs the slave node
and moves; the master node runs. Every control decision is the nodes'
(slave.node, master.node), the same code the distributed roles drive.
Deterministic for a seed: one SeedSequence spawns the generators of the start
pose, the sonar noise, each link direction and the epochs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any

from telehaptic.common.config import Config
from telehaptic.common.maps import MapSpec
from telehaptic.common.outcome import ABORTED, END_REASON
from telehaptic.common.ports import QUIT_STOPPED_MPS, Link, taken_as_exact
from telehaptic.drivers.nodes import TelemetryLink, master_values, robot_tick, slave_values, tick_ns
from telehaptic.master.keys import InputTrack
from telehaptic.master.node import MasterNode
from telehaptic.master.operators import make_operator
from telehaptic.netem.delayline import Fault, LinkParams, SimLink, outage_faults
from telehaptic.person.keyboard import Console, PanelView, WallPace
from telehaptic.results.summary import build_summary, slave_side
from telehaptic.session import SessionOptions, apply_options
from telehaptic.slave.node import SlaveNode
from telehaptic.slave.plant import Plant, SessionRngs

if TYPE_CHECKING:
    from telehaptic.telemetry.handoff import Telemetry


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
    believed: list = field(default_factory=list)  # (x, y, phi) the operator acted on, or None


def link_params(cfg: Config) -> LinkParams:
    lc = cfg.link
    jitter_s = lc.jitter_ms / 1000.0
    return LinkParams(delay_s=lc.delay_s, jitter_s=jitter_s, loss=lc.loss, rate_bps=lc.rate_bps, reorder=lc.reorder)


@dataclass
class SimSession:
    """Both sides of a simulated session, built from the config and the seed (the
    parity test builds the distributed drivers from the same parts)."""

    cfg: Config
    opts: SessionOptions
    spec: MapSpec
    faults: list[Fault] = field(default_factory=list)

    def __post_init__(self) -> None:
        cfg = self.cfg
        self.rngs = SessionRngs.of(self.opts.seed)
        self.epochs = tuple(int(x) for x in self.rngs.epoch.integers(0, 2**32, size=2))  # slave, master
        self.link = SimLink(
            link_params(cfg), (self.rngs.m2s, self.rngs.s2m), outage_faults(cfg.link.outages_s) + list(self.faults)
        )
        self.plant = Plant(self.spec, cfg, self.rngs.start)
        self.exact = taken_as_exact(cfg, self.link.exact)
        self.slave = SlaveNode(cfg, self.opts.algorithm, self.spec.goal, self.spec.size_m, self.epochs[0], self.exact)
        operator = make_operator(cfg.operator, cfg.wheel, cfg.robot, cfg.automaton.v_max_mps)
        self.master = MasterNode(cfg, self.epochs[1], operator, self.exact)


def run_sim(
    opts: SessionOptions,
    base_cfg: Config,
    spec: MapSpec,
    trace: Trace | None = None,
    telemetry: Telemetry | None = None,
    faults: Sequence[Fault] = (),
    links: Callable[[Link, Link], tuple[Link, Link]] | None = None,
    realtime: bool = False,
    console: Console | None = None,
    replay: InputTrack | None = None,
    recorded: list[InputTrack] | None = None,
    interruptible: bool = False,
) -> dict[str, Any]:
    """Run one simulated session and return its summary (docs/contract.md); with a
    `telemetry.Telemetry`, log it on the virtual clock as it runs. `faults`: link
    changes on virtual time (an outage, a delay step); `links`, for tests: a
    function (master end, slave end) -> (master link, slave link) wrapping them.
    `realtime`: tick k at k dt on the wall clock; `console` (telehaptic.person.keyboard.Console):
    a person's keys drive the master's operator and its panel shows the session; `replay`:
    a recorded person's input, tick by tick, drives it instead; `recorded`: a list that
    gets the input the session ran on (master.keys.InputTrack); `interruptible` (`telehaptic sim`):
    Ctrl-C ends the session with its summary so far (`end_reason` "interrupted") instead of
    raising KeyboardInterrupt."""
    cfg = apply_options(base_cfg, opts)
    sim = SimSession(cfg, opts, spec, list(faults))
    m_link: Link = sim.link.master
    s_link: Link = sim.link.slave
    if links is not None:
        m_link, s_link = links(m_link, s_link)
    if telemetry is not None:
        m_link, s_link = TelemetryLink(m_link, telemetry, sim.link), TelemetryLink(s_link, telemetry, sim.link)
    rate, dt = cfg.session.rate_hz, 1.0 / cfg.session.rate_hz
    ticks = _Ticks(sim, m_link, s_link, telemetry, trace, console, replay)
    pace = WallPace(rate) if realtime else None
    k = 0
    interrupted = False
    try:
        for k in range(int(math.ceil(cfg.session.time_limit_s * rate))):
            if ticks.tick(k, pace.wait(k) if pace is not None else k * dt):
                break
    except KeyboardInterrupt:  # Ctrl-C: the session so far is summarised, as under `run`
        if not interruptible:
            raise
        sim.plant.outcome, interrupted = ABORTED, True
    if recorded is not None:
        recorded.append(ticks.track)
    slave = slave_side(sim.slave, sim.plant, spec.name, (k + 1) * dt)
    lines = sim.link.lines
    return build_summary(
        cfg,
        opts,
        slave,
        sim.master.report(),
        link={"m2s_lost": lines["m2s"].counters.lost, "s2m_lost": lines["s2m"].counters.lost},
        end_reason="interrupted" if interrupted else END_REASON[sim.plant.outcome],
    )


@dataclass
class _Ticks:
    """One simulated tick after another: the link advanced to the tick, the slave's node then
    the master's, the trace and the telemetry; a person's hand from the console or a replay."""

    sim: SimSession
    m_link: Link
    s_link: Link
    tel: Telemetry | None
    trace: Trace | None
    console: Console | None
    replay: InputTrack | None
    track: InputTrack = field(default_factory=InputTrack)

    def tick(self, k: int, now_s: float) -> bool:
        """Tick k (at now_s on the session's clock); True when the session is over."""
        sim, tel, cfg = self.sim, self.tel, self.sim.cfg
        rate, dt = cfg.session.rate_hz, 1.0 / cfg.session.rate_hz
        t_ns = tick_ns(k, rate)
        hand = self.console.hand(now_s) if self.console is not None else None
        if hand is None and self.replay is not None:
            hand = self.replay.at(k)
        if hand is not None:
            self.track = self.track.then(k, hand)
        sim.link.advance(t_ns)
        inline = k % cfg.session.perception_divider == 0
        s_out, pose, ended = robot_tick(sim.slave, sim.plant, self.s_link, k, t_ns, inline, sim.rngs.sonar, tel=tel)
        m_out = sim.master.tick(t_ns, self.m_link, hand)
        new_pose = sim.plant.pose
        if self.trace is not None:
            _record(self.trace, (k + 1) * dt, new_pose, s_out, m_out)
        if tel is not None:
            tel.state(t_ns, int(s_out.step.guidance.state))
            values = slave_values(sim.slave, s_out, pose, new_pose) | master_values(sim.master, m_out, hand)
            pose_now = (new_pose.x_m, new_pose.y_m, new_pose.phi_rad)
            tel.tick(t_ns, values, pose_now, believed=m_out.step.believed_pose)
        if ended:
            return True
        if self.console is not None:
            self.console.show(partial(panel_view, sim, cfg, (k + 1) * dt, s_out, m_out, hand), now_s)
            if self.console.quitting and abs(s_out.v_mps) < QUIT_STOPPED_MPS:  # q: the robot has stopped first
                sim.plant.outcome = ABORTED
                return True
        return False


def panel_view(sim: SimSession, cfg: Config, t_s: float, s_out, m_out, hand) -> PanelView:
    """The person's panel (telehaptic.person.keyboard) as the simulation knows the session: the
    robot where it is, a simulated link's round trip its configured delay twice."""
    pose, goal = sim.plant.pose, sim.spec.goal
    return PanelView.of(
        cfg,
        t_s,
        m_out.step.force_m,
        s_out.v_mps,
        s_out.step.guidance.state,
        (pose.x_m, pose.y_m),
        (goal[0], goal[1]),
        2.0 * cfg.link.delay_s,
        (sim.master.outbox.frame_bytes, sim.slave.outbox.frame_bytes),
        hand,
    )


def _record(trace: Trace, t_s: float, pose, s_out, m_out) -> None:
    trace.t_s.append(t_s)
    trace.x_m.append(pose.x_m)
    trace.y_m.append(pose.y_m)
    trace.phi_rad.append(pose.phi_rad)
    trace.force_s.append(s_out.step.force_s)
    trace.force_m.append(m_out.step.force_m)
    trace.v_mps.append(s_out.v_mps)
    trace.state.append(int(s_out.step.guidance.state))
    trace.s2m_sent.append(s_out.sent_wave)
    trace.m2s_sent.append(m_out.sent_wave)
    trace.believed.append(m_out.step.believed_pose)
