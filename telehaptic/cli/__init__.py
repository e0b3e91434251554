"""The edge: the command line parsed into typed options, and one function per command that
hands them to the wings. Nothing below imports cli."""
