"""The slave's tick with a real world: what the operator's command may make the robot do."""

import math

import pytest

from telehaptic.common.kinematics import Pose
from telehaptic.common.maps import map_from_dict
from telehaptic.common.wire import WaveMsg
from telehaptic.session import band_of
from telehaptic.slave.step import SlaveParams, initial_state, slave_step
from telehaptic.slave.world import World


@pytest.fixture
def cfg(cfg):
    """These tests drive the command omega_m itself: the thesis's operator, whose PD runs on
    the master (operator.heading "measured"; the default "local" sends a heading offset)."""
    from tests.configs import replace_section

    return replace_section(cfg, "operator", heading="measured")


DT = 0.05


def _spec(walls=()):
    return map_from_dict(
        {
            "name": "t",
            "size_m": [10.0, 10.0],
            "start": {"x": 5.0, "y": 5.0, "theta_deg": 0.0},
            "goal": {"x": 9.0, "y": 9.0, "radius_m": 0.2},
            "walls": [{"from": list(a), "to": list(b), "thickness_m": t} for a, b, t in walls],
        },
        "test",
        0.267,
    )


def _pull_back(cfg, walls, v_back_mps=-0.3, ticks=200):
    """The operator's wave asks for `v_back_mps` on every tick; returns (world, min clearance, any contact)."""
    world = World(_spec(walls), cfg.robot, cfg.sonar, Pose(5.0, 5.0, 0.0))
    sp = SlaveParams(cfg, "prf", (9.0, 9.0, 0.2), (10.0, 10.0), DT, band_of(cfg), 1)
    state = initial_state(sp)
    b = cfg.wave.b
    u = v_back_mps * b / math.sqrt(2.0 * b)  # xdot_s = sqrt(2b) u_s / b with no force, eq. 3-7
    energy, clearance, hit = 0.0, math.inf, None
    for k in range(ticks):
        energy += 0.5 * u * u * DT
        wave = WaveMsg(7, k + 1, k, int(k * DT * 1e9), (u,), energy)
        out, state = slave_step(state, sp, world.pose, world.sense(None), wave, None, int(k * DT * 1e9))
        world.move(out.v_mps, out.omega_radps, DT)
        clearance = min(clearance, world.clearance_m())
        hit = hit or world.contact()
    return world, clearance, hit


def test_the_robot_does_not_back_into_what_is_behind_it(cfg):
    # A wall across the world 1 m behind the robot's body; the operator keeps pulling back.
    world, clearance, hit = _pull_back(cfg, [((3.6, 0.0), (3.6, 10.0), 0.1)])
    assert hit is None
    assert world.pose.x_m < 4.5  # it did reverse, most of the way ...
    # ... and stopped at the rear guard: a tick's travel late, and half the sonar median's window more
    lag_ticks = 1 + cfg.sonar.median_window // 2
    assert clearance >= cfg.automaton.d_min_m - 0.3 * DT * lag_ticks - 1e-6


def test_with_nothing_behind_the_same_command_keeps_reversing(cfg):
    world, _, hit = _pull_back(cfg, [])
    assert hit is None and world.pose.x_m == pytest.approx(5.0 - 0.3 * 200 * DT, abs=0.05)


def _perceived(force):
    from telehaptic.common.automaton import Guidance, State
    from telehaptic.slave.step import Perception

    return Perception(Pose(5.0, 5.0, 0.0), force, (force, 0.0), Guidance(State.NO_OBSTACLE, 0.0, 0.5), None)


def test_the_force_signal_holds_f_s_at_the_port_until_it_leaves_its_band(cfg):
    """deadband.signal = "force" (section 4-2-1): eq. 3-10/3-11 on F_s; the wave carries the
    held force, so the operator feels F_s low-passed (Fig. 5-2)."""
    from telehaptic.common.deadband import Deadband
    from telehaptic.common.wave import slave_encode

    band = Deadband("relative", epsilon=0.2, delta_min=0.01)
    sp = SlaveParams(cfg, "prf", (9.0, 9.0, 0.2), (10.0, 10.0), DT, Deadband(), True, band)
    state = initial_state(sp)
    held = []
    u = 1.0
    for k, force in enumerate((0.5, 0.55, 0.59, 0.61, 0.3, 0.305)):
        wave = WaveMsg(7, k + 1, k, int(k * DT * 1e9), (u,), 0.5 * u * u * DT * (k + 1))
        out, state = slave_step(state, sp, Pose(5.0, 5.0, 0.0), None, wave, None, _perceived(force))
        held.append(out.port_force_n)
        assert out.force_s == force  # the generator's F_s is kept for the observers
        assert out.v_s == pytest.approx(slave_encode(out.v_mps, out.port_force_n, cfg.wave.b))
    # 0.5 sent; 0.55 and 0.59 inside 0.2 * 0.5 = 0.1; 0.61 leaves it; 0.3 leaves 0.122; 0.305 does not
    assert held == [0.5, 0.5, 0.5, 0.61, 0.3, 0.3]
    assert (state.force_coder.samples, state.force_coder.sent) == (6, 3)


def test_local_heading_runs_eq_4_2_on_the_robot_towards_gamma_c_plus_the_offset(cfg):
    """operator.heading "local" (issue 16): omega is the PD of eq. 4-2 on the robot's own heading
    towards gamma_c plus the operator's offset; a command's omega_m is not used, and in unsafe
    the PD lets go."""
    from telehaptic.common.automaton import Guidance, State
    from telehaptic.common.deadband import Deadband
    from telehaptic.common.wire import CmdMsg
    from telehaptic.slave.step import Perception
    from tests.configs import replace_section

    local = replace_section(cfg, "operator", heading="local")
    sp = SlaveParams(local, "prf", (9.0, 9.0, 0.2), (10.0, 10.0), DT, Deadband(), True)

    def omega(gamma, offset, state=State.NO_OBSTACLE, phi=0.0):
        seen = Perception(Pose(5.0, 5.0, phi), 0.0, (0.0, 0.0), Guidance(state, gamma, 0.5), None)
        cmd = CmdMsg(7, 1, 0, 0, 2.5, offset)  # omega_m 2.5 rad/s: ignored here
        wave = WaveMsg(7, 1, 0, 0, (1.0,), 0.5 * DT)
        out, _ = slave_step(initial_state(sp), sp, Pose(5.0, 5.0, phi), None, wave, cmd, seen)
        return out.omega_radps

    kp = local.operator.kp
    assert omega(0.3, 0.0) == pytest.approx(kp * 0.3)  # the first step has no derivative
    assert omega(0.3, -0.3) == pytest.approx(0.0, abs=1e-12)  # the operator steers 0.3 rad right of it
    assert omega(0.3, 0.0, phi=0.5) == pytest.approx(kp * -0.2)  # on the robot's heading of this tick
    assert omega(0.3, 0.0, state=State.UNSAFE) != pytest.approx(kp * 0.3)  # the take-over steers


@pytest.mark.parametrize("algorithm, low_passed", [("vfh", True), ("prf", False)])
def test_vfh_s_force_reaches_the_port_through_its_low_pass(cfg, algorithm, low_passed):
    """vfh.force_lowpass_s: a step of VFH+'s F_s reaches the port as a first-order rise of that
    time constant (the generator's F_s itself is kept for the observers); PRF's is untouched."""
    from telehaptic.common.deadband import Deadband
    from tests.configs import replace_section

    tau = 0.2
    cfg = replace_section(cfg, "vfh", force_lowpass_s=tau)
    sp = SlaveParams(cfg, algorithm, (9.0, 9.0, 0.2), (10.0, 10.0), DT, Deadband(), True)
    state = initial_state(sp)
    port = []
    for k in range(8):
        wave = WaveMsg(7, k + 1, k, int(k * DT * 1e9), (1.0,), 0.5 * DT * (k + 1))
        out, state = slave_step(state, sp, Pose(5.0, 5.0, 0.0), None, wave, None, _perceived(0.8))
        assert out.force_s == 0.8
        port.append(out.port_force_n)
    if not low_passed:
        assert port == [0.8] * 8
        return
    a = DT / (tau + DT)
    assert port == pytest.approx([0.8 * (1.0 - (1.0 - a) ** (k + 1)) for k in range(8)])
