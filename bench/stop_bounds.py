"""The stop bounds of docs/reliability.md, measured on virtual time: map 1, PRF, 200 ms,
relative 0.2, outages of 0.5 s at 3 s, 2 s at 6 s and 10 s at 11 s in one direction, with
the command and guidance sent every tick (--profile dense) and coded (the default). For each
outage: how long after it began the robot was still for good (until the outage ended),
against the bound; tests/integration/test_faults_sim.py asserts the same bounds.

  python -m bench.stop_bounds
"""

from __future__ import annotations

from telehaptic.common.config import Config
from telehaptic.configfile import load_config
from telehaptic.drivers.sim import Trace, run_sim
from telehaptic.maps_io import load_map
from telehaptic.netem.delayline import Fault
from telehaptic.session import SessionOptions

DELAY_S, TICK_S = 0.2, 0.05
WINDOWS_S = [(3.0, 3.5), (6.0, 8.0), (11.0, 21.0)]
OPTS = SessionOptions(map="map1", delay_ms=1000 * DELAY_S, deadband="relative:0.2", time_limit_s=150.0)


def still_from_s(trace: Trace, start_s: float, end_s: float) -> float | None:
    """Seconds after start_s from which the robot did not move until end_s (None: it moved
    to the end, e.g. an outage shorter than the latch)."""
    window = [(t - TICK_S, v) for t, v in zip(trace.t_s, trace.v_mps, strict=True) if start_s <= t - TICK_S <= end_s]
    moving = [t for t, v in window if v != 0.0]
    if not moving:
        return 0.0
    return None if moving[-1] == window[-1][0] else moving[-1] + TICK_S - start_s


def outage(direction: str, start_s: float, end_s: float) -> tuple[Fault, Fault]:
    return Fault.of(start_s, direction, outage=True), Fault.of(end_s, direction, outage=False)


def bound_s(cfg: Config, direction: str) -> float:
    t = cfg.transport
    if direction == "m2s":  # the last command, latched W and ramped over R
        return DELAY_S + t.watchdog_s + t.watchdog_ramp_s + TICK_S
    return 2 * DELAY_S + 2 * t.watchdog_s + t.watchdog_ramp_s + 2 * TICK_S  # through the blind master


def stop_table() -> str:
    """For each direction, the command and guidance every tick (--profile dense) and coded (the
    default): when the robot was still for good after each outage began, against the bound."""
    lines = [
        "| outages | streams | goal s | energy min J | stops (longest s) | still from, s after each began | bound s |",
        "|---|---|---|---|---|---|---|",
    ]
    for direction in ("m2s", "s2m"):
        for profile in ("dense", "default"):
            cfg = load_config(profile=profile)
            faults = [f for a, b in WINDOWS_S for f in outage(direction, a, b)]
            trace = Trace()
            s = run_sim(OPTS, cfg, load_map(OPTS.map, cfg.robot.body_radius_m), trace, faults=faults)
            still = [still_from_s(trace, a, b) for a, b in WINDOWS_S]
            e = s["energy"]
            lines.append(
                f"| {direction} | {'every tick (dense)' if profile == 'dense' else 'coded (default)'} "
                f"| {s['time_s']:.2f}{'' if s['reached_goal'] else ' (no goal)'} "
                f"| {min(e['forward_min_j'], e['backward_min_j']):.3f} "
                f"| {s['stops']['count']} ({s['stops']['longest_s']:.2f}) "
                f"| {', '.join('moving' if x is None else f'{x:.2f}' for x in still)} "
                f"| {bound_s(cfg, direction):.2f} |"
            )
    return (
        "`telehaptic sim --map map1 --delay-ms 200 --deadband relative:0.2` with outages of 0.5 s at 3 s, 2 s at "
        "6 s and 10 s at 11 s in one direction (on virtual time):\n\n" + "\n".join(lines) + "\n"
    )


def main() -> None:
    print(stop_table(), end="")


if __name__ == "__main__":
    main()
