"""What the two drivers (telehaptic.drivers.sim on virtual time, telehaptic.drivers.roles on the
wall clock) share around the nodes: the tick's time, the robot side's tick
(sense, the slave node, move) and the telemetry of a tick. No control
decision is taken here: the nodes take them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

import numpy as np

from telehaptic.common.kinematics import Pose
from telehaptic.common.ports import Link
from telehaptic.master.node import MasterNode, MasterTick
from telehaptic.master.operators import HandInput
from telehaptic.slave.node import SlaveNode, SlaveTick
from telehaptic.slave.plant import Plant
from telehaptic.slave.step import Perception

if TYPE_CHECKING:
    from telehaptic.telemetry.handoff import Telemetry


def tick_ns(k: int, rate_hz: float) -> int:
    """The nominal time of tick k: both sides stamp and integrate on this schedule
    (a late tick that catches up would otherwise look like a burst of energy)."""
    return int(round(k * 1e9 / rate_hz))


class Clock(Protocol):
    now_ns: int


class TelemetryLink:
    """A Link that also hands a telemetry.Telemetry each frame it sends (at the driver's
    `clock.now_ns`), so that the recording's sent events are the packets the node counted;
    the telemetry's flusher decodes them, not the loop."""

    def __init__(self, link: Link, tel: Telemetry, clock: Clock) -> None:
        self.link, self.tel, self.clock = link, tel, clock

    @property
    def exact(self) -> bool:
        return self.link.exact

    def send(self, key: str, data: bytes) -> None:
        self.link.send(key, data)
        self.tel.sent_frame(key, self.clock.now_ns, data)

    def drain(self, stream: str) -> list[bytes]:
        return self.link.drain(stream)


def robot_tick(
    node: SlaveNode,
    plant: Plant,
    link: Link,
    k: int,
    now_ns: int,
    sense: bool,
    rng_sonar: np.random.Generator,
    perception: Perception | None = None,
    peer_present: bool = True,
    tel: Telemetry | None = None,
) -> tuple[SlaveTick, Pose, bool]:
    """The robot side's tick k: sense (when `sense`), the slave node, move. Returns the
    node's tick, the pose before it, and whether the run ended (collision or goal)."""
    dt = node.params.dt_s
    pose = plant.pose
    ranges = plant.world.sense(rng_sonar) if sense else None
    speed_before = node.state.speed_mps  # the speed the perception used
    out = node.tick(now_ns, link, pose, ranges, perception, peer_present)
    if tel is not None and ranges is not None:
        s = out.step
        tel.perception(now_ns, pose, ranges, speed_before, s.guidance, s.vfh_result, node.state.vfh)
    plant.move(out.v_mps, out.omega_radps, dt)
    return out, pose, plant.ended((k + 1) * dt)


def actual_motion(before: Pose, after: Pose, dt_s: float) -> tuple[float, float]:
    """The robot's measured (v, omega) over one tick, from its poses."""
    dx, dy = after.x_m - before.x_m, after.y_m - before.y_m
    v = (dx * math.cos(before.phi_rad) + dy * math.sin(before.phi_rad)) / dt_s
    dphi = math.remainder(after.phi_rad - before.phi_rad, 2.0 * math.pi)
    return v, dphi / dt_s


def slave_values(node: SlaveNode, out: SlaveTick, before: Pose, after: Pose) -> dict[str, float]:
    """The slave's telemetry scalars of one tick (entity -> value)."""
    s = out.step
    v, omega = actual_motion(before, after, node.params.dt_s)
    return {
        "/force/F_s": s.force_s,
        "/wave/u_s": s.u_s,
        "/wave/v_s": s.v_s,
        "/robot/v_cmd": s.xdot_s,
        "/robot/omega_cmd": node.state.omega_cmd_radps,
        "/robot/v": v,
        "/robot/omega": omega,
        "/robot/watchdog_scale": out.command_scale,
        "/energy/forward_j": node.forward.last_j,
    }


def master_values(node: MasterNode, out: MasterTick, hand: HandInput | None = None) -> dict[str, float]:
    """The master's series; with a person (or a replay) at the wheel, their raw input too, so a
    user study can be replayed and compared with the autopilot."""
    s = out.step
    values = {
        "/force/F_m": s.force_m,
        "/wave/u_m": s.u_m,
        "/wave/v_m": s.v_m,
        "/operator/feedback_scale": out.operator_scale,
        "/energy/backward_j": node.backward.last_j,
    }
    if hand is not None:
        values |= {"/operator/input/speed": hand.speed, "/operator/input/turn": hand.turn}
    return values
