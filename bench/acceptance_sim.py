"""The simulated-session acceptance grid: 3 maps x PRF/VFH+ x seeds 0-9 under the
thesis's conditions (sets 1-3 of section 4-2-1).

    .venv/bin/python bench/acceptance_sim.py

Prints a Markdown table: goals, collisions, mean time, mean s2m_wave
reduction and the lowest channel energy per cell.
"""

from __future__ import annotations

import statistics
import sys
import time

from telehaptic.configfile import load_config
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions
from telehaptic.sim import run_sim

CONDITIONS = [(0.0, "none"), (200.0, "none"), (200.0, "relative:0.2"), (200.0, "constant:0.1")]


def main() -> int:
    cfg = load_config()
    t0 = time.perf_counter()
    print(
        "| delay | deadband | map | algorithm | goal | collisions | time s (mean) | s2m reduction % (mean) "
        "| m2s reduction % (mean) | min energy J |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for delay, deadband in CONDITIONS:
        for map_name in ("map1", "map2", "map3"):
            spec = load_map(map_name, cfg.robot.body_radius_m)
            for algorithm in ("prf", "vfh"):
                runs = [
                    run_sim(
                        SessionOptions(map=map_name, algorithm=algorithm, seed=seed, delay_ms=delay, deadband=deadband),
                        cfg,
                        spec,
                    )
                    for seed in range(10)
                ]
                goals = sum(r["reached_goal"] for r in runs)
                hits = sum(r["collided"] for r in runs)
                t = statistics.mean(r["time_s"] for r in runs)
                red_s = statistics.mean(r["streams"]["s2m_wave"]["reduction_pct"] for r in runs)
                red_m = statistics.mean(r["streams"]["m2s_wave"]["reduction_pct"] for r in runs)
                e = min(min(r["energy"].values()) for r in runs)
                print(
                    f"| {delay:g} ms | {deadband} | {map_name} | {algorithm} | {goals}/10 | {hits}/10 | {t:.1f} "
                    f"| {red_s:.1f} | {red_m:.1f} | {e:.3g} |",
                    flush=True,
                )
    print(f"\n{4 * 3 * 2 * 10} runs in {time.perf_counter() - t0:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
