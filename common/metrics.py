"""The run summary's figures (docs/contract.md "Run summary JSON"), as pure functions."""

from __future__ import annotations

import math

BITS_PER_VALUE = 32  # the thesis's bandwidth measure (section 4-2, Table 4-5)
# Table 3-2 and section 5-1-3: force JND 7-15 %, the thesis takes 10 % "of the feedback
# force"; its forces are scaled to [0, 1] N (psi = 1, section 6-2), so 0.1 N of full scale.
FORCE_JND_N = 0.1


def reduction_pct(samples: int, sent: int) -> float:
    """100 (1 - sent/samples); 0 when nothing was offered."""
    return 100.0 * (1.0 - sent / samples) if samples else 0.0


def stream_figures(samples: int, sent: int, message_bytes: int, time_s: float, rejected: int) -> dict:
    """One entry of `streams`: counts, reduction and the two bit rates."""
    per_s = 1.0 / time_s if time_s > 0 else 0.0
    return {
        "samples": samples,
        "sent": sent,
        "reduction_pct": round(reduction_pct(samples, sent), 3),
        "payload_bps": round(BITS_PER_VALUE * sent * per_s, 3),
        "message_bps": round(8 * message_bytes * per_s, 3),
        "rejected": rejected,
    }


class RunningRms:
    """Root mean square of a stream of values, without keeping them."""

    def __init__(self) -> None:
        self.n = 0
        self.sum_sq = 0.0

    def add(self, x: float) -> None:
        self.n += 1
        self.sum_sq += x * x

    @property
    def value(self) -> float:
        return math.sqrt(self.sum_sq / self.n) if self.n else 0.0
