"""How a session ends, in one vocabulary for both drivers: the plant's outcome (the
summary's `reached_goal` / `collided` / `timed_out`, or aborted) and the reason each gives
the session's end (the summary's `end_reason`, the slave's `s2m/end` message)."""

REACHED_GOAL, COLLIDED, TIMED_OUT, ABORTED = "reached_goal", "collided", "timed_out", "aborted"

# outcome -> the end's reason; an aborted run that still ended well is a person's quit
END_REASON = {REACHED_GOAL: "goal", COLLIDED: "collision", TIMED_OUT: "time limit", ABORTED: "quit"}
END_REASONS = tuple(END_REASON.values())  # what the slave's s2m/end may say
QUIT_REASONS = (END_REASON[ABORTED],)  # what the master's m2s/end may say: a person quit, the robot stopped

# why a distributed role ends before its session does (its report's `reason`): the peer it
# lost (the slave's word for it, the master's), no start, or a SIGTERM/SIGINT
PEER_LOST = {"slave": "master lost", "master": "slave gone"}
NO_START, STOPPED = "no start", "stopped"
