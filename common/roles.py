"""The two roles of a distributed session, and which is at the other end: alone in its
module, so that what only names a role (the CLI's chatter, `--help`) imports nothing else."""

from __future__ import annotations

PEER_OF = {"slave": "master", "master": "slave"}  # the role at the other end
