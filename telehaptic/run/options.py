"""`telehaptic run`'s own options, as the command line gives them (telehaptic.cli.options)."""

from __future__ import annotations

from dataclasses import dataclass, field

from telehaptic.person.inputs import InputFiles
from telehaptic.telemetry.viewer import ViewerOptions


@dataclass(frozen=True)
class RunOptions:
    """`telehaptic run`'s own options: where run folders go, the relay's transport, whether the
    run goes without credentials, the
    recording (none with `no_recording`; also copied to `rrd`), the summary's --json file,
    the live viewer, and a person's input files."""

    runs_dir: str = "runs"
    transport: str = "tcp"
    insecure: bool = False  # no pairing for the run (it makes one otherwise)
    no_recording: bool = False
    rrd: str | None = None
    json: str | None = None
    viewer: ViewerOptions = field(default_factory=ViewerOptions)
    inputs: InputFiles = field(default_factory=InputFiles)
