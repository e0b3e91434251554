"""The two drivers of the one node per side: `sim` on virtual time (one process) and the
distributed roles on the wall clock, and the nodes and real-time loop they share. Imports
the wings below it (link, person, telemetry, results) and the foundation."""
