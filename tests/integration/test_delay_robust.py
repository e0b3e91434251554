"""Issue 16: shared control that reaches the goal at any one-way delay up to 1 s.

With the thesis's operator (operator.heading "measured": the PD on the master, on the
heading the delayed guidance reports) the heading loop closes through the round trip:
at 500 ms and more the robot circles. "predicted" (a Smith predictor on the master)
and "local" (eq. 4-2 on the robot, towards the operator's intent) take the delay out
of the loop. The full grid is BENCHMARKS.md's (config/experiments/delay.toml)."""

import pytest

from telehaptic.drivers.sim import run_sim
from telehaptic.maps_io import load_map
from telehaptic.netem.delayline import Fault
from telehaptic.session import SessionOptions
from tests.configs import replace_section


def _run(cfg, map_name, algorithm, delay_ms, heading, faults=(), time_limit_s=120.0):
    cfg = replace_section(cfg, "operator", heading=heading)
    cfg = replace_section(cfg, "session", time_limit_s=time_limit_s)
    opts = SessionOptions(map=map_name, algorithm=algorithm, delay_ms=delay_ms, deadband="relative:0.2")
    return run_sim(opts, cfg, load_map(map_name, cfg.robot.body_radius_m), faults=faults)


def _passive(s):
    return s["energy"]["forward_min_j"] >= 0.0 and s["energy"]["backward_min_j"] >= 0.0


@pytest.mark.parametrize("map_name", ["map2", "map3"])
@pytest.mark.parametrize("algorithm", ["prf", "vfh"])
def test_the_robot_closing_the_heading_loop_reaches_the_goal_at_1_s(cfg, map_name, algorithm):
    far = _run(cfg, map_name, algorithm, 1000.0, "local")
    assert far["reached_goal"] and not far["collided"] and _passive(far), far["time_s"]
    near = _run(cfg, map_name, algorithm, 0.0, "local")
    assert far["time_s"] <= 1.5 * near["time_s"], (far["time_s"], near["time_s"])


def test_the_predicted_heading_steadies_the_thesis_loop_at_500_ms(cfg):
    """The thesis's structure (the PD on the master, omega raw over the link) with the heading
    predicted: map 2 with PRF at 500 ms circles to the time limit with the measured heading and
    reaches the goal with the predicted one. On the raw sonar reading: the default's median of 3
    adds a tick to the loop the predictor closes, and at 500 ms that one circles too."""
    cfg = replace_section(cfg, "sonar", median_window=1)
    measured = _run(cfg, "map2", "prf", 500.0, "measured", time_limit_s=90.0)
    assert not measured["reached_goal"] and measured["path_length_m"] > 25.0  # it circles
    predicted = _run(cfg, "map2", "prf", 500.0, "predicted", time_limit_s=90.0)
    assert predicted["reached_goal"] and not predicted["collided"] and _passive(predicted)


def test_a_delay_step_to_1_s_and_back_does_not_destabilise_it(cfg):
    step = [Fault.of(6.0, "both", delay_s=1.0), Fault.of(16.0, "both", delay_s=0.2)]
    s = _run(cfg, "map2", "vfh", 200.0, "local", faults=step)
    assert s["reached_goal"] and not s["collided"] and _passive(s), s["time_s"]
    steady = _run(cfg, "map2", "vfh", 200.0, "local")
    assert s["time_s"] <= 1.5 * steady["time_s"], (s["time_s"], steady["time_s"])


def test_the_operator_view_predicts_where_the_robot_will_be(cfg):
    """operator.heading "predicted": the view's pose (/map/operator_view) is the reported one
    carried on by the commands sent since, so it is where the robot is when this tick's
    command takes effect, a one-way delay on: at 500 ms on map 2 its mean error is a tenth of
    the reported position's (0.04 against 0.33 m)."""
    import math

    from telehaptic.drivers.sim import Trace

    cfg = replace_section(cfg, "operator", heading="predicted")
    trace = Trace()
    spec = load_map("map2", cfg.robot.body_radius_m)
    run_sim(SessionOptions(map="map2", algorithm="vfh", delay_ms=500.0), cfg, spec, trace=trace)
    lag = 10  # ticks of one way at 20 Hz
    believed, reported = [], []
    for k in range(lag + 1, len(trace.t_s) - lag):
        if trace.believed[k] is None:
            continue
        at_effect = (trace.x_m[k + lag - 1], trace.y_m[k + lag - 1])
        believed.append(math.dist(trace.believed[k][:2], at_effect))
        reported.append(math.dist((trace.x_m[k - lag - 1], trace.y_m[k - lag - 1]), at_effect))
    assert len(believed) > 200
    assert sum(believed) / len(believed) < 0.25 * sum(reported) / len(reported)
