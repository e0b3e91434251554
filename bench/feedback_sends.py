"""Where the feedback's samples go: for each cell of set 3 (200 ms, relative 0.2 and
constant 0.1, maps 1-3, PRF and VFH+), why each backward-wave sample was sent (the band, a
sign flip, the refresh), and what a first-order-hold coder (the receiver extrapolating from
the last two samples sent; the sender coding against that prediction) would have sent on
the same run's uncompressed v_s.

    .venv/bin/python -m bench.feedback_sends [--profile NAME] [--seed N] [--set KEY=VALUE ...]

One seed per cell, on the default profile unless --profile says otherwise.
"""

from __future__ import annotations

import argparse
import collections

from telehaptic.common import deadband as db
from telehaptic.configfile import load_config
from telehaptic.drivers.sim import run_sim
from telehaptic.maps_io import load_map
from telehaptic.session import SessionOptions
from telehaptic.slave import node as slave_node

BANDS = {"relative:0.2": lambda last: 0.2 * abs(last), "constant:0.1": lambda last: 0.1}


def _reason(state: db.CoderState, value: float, band: db.Deadband, reference: float | None) -> str:
    if state.last_sent is None:
        return "first"
    held = state.last_sent if reference is None else reference
    if abs(value - held) >= band.width(held):
        return "band"
    return "sign" if value * held < 0.0 else "refresh"


def _traced_run(cfg, opts, spec) -> tuple[dict, collections.Counter, list[float]]:
    """The session, with the slave's wave coder watched: why each sample went, and every v_s."""
    reasons: collections.Counter = collections.Counter()
    values: list[float] = []
    real = db.code

    def code(state, value, band, refresh_after=0, riding=False, reference=None):
        send, new = real(state, value, band, refresh_after, riding, reference)
        values.append(value)
        if send:
            reasons[_reason(state, value, band, reference)] += 1
        return send, new

    slave_node.code = code  # the slave node's coder, this process only
    try:
        summary = run_sim(opts, cfg, spec)
    finally:
        slave_node.code = real
    return summary, reasons, values


def held_cut(values: list[float], width, first_order: bool) -> float:
    """% of samples a coder would withhold: a hold (zero order) or the two-sample slope."""
    sent, last, before = 0, None, None
    for k, x in enumerate(values):
        if last is None:
            go = True
        else:
            guess = last[1]
            if first_order and before is not None:
                guess += (last[1] - before[1]) / (last[0] - before[0]) * (k - last[0])
            go = abs(x - guess) >= width(guess) or x * guess < 0.0
        if go:
            sent, before, last = sent + 1, last, (k, x)
    return 100.0 * (1.0 - sent / len(values))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default", help="the profile (as --profile)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="over the profile's keys")
    args = ap.parse_args()
    cfg = load_config(overrides=args.set, profile=args.profile)
    print("| cell | time s | cut % | sends: band / refresh / sign | zero-order hold on v_s % | first-order % |")
    print("|---|---|---|---|---|---|")
    for map_name in ("map1", "map2", "map3"):
        spec = load_map(map_name, cfg.robot.body_radius_m)
        for algorithm in ("prf", "vfh"):
            plain = SessionOptions(map=map_name, algorithm=algorithm, seed=args.seed, delay_ms=200.0, deadband="none")
            _, _, uncoded = _traced_run(cfg, plain, spec)
            for band in BANDS:
                opts = SessionOptions(map=map_name, algorithm=algorithm, seed=args.seed, delay_ms=200.0, deadband=band)
                summary, why, _ = _traced_run(cfg, opts, spec)
                fb = summary["feedback"]
                cut = 100.0 * (1.0 - fb["sent"] / fb["samples"])
                zoh, foh = held_cut(uncoded, BANDS[band], False), held_cut(uncoded, BANDS[band], True)
                print(
                    f"| {map_name} {algorithm.upper()} {band} | {summary['time_s']:.1f} | {cut:.1f} "
                    f"| {why['band']} / {why['refresh']} / {why['sign']} | {zoh:.1f} | {foh:.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
