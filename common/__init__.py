"""The pure core of telehaptic: every method of the thesis, free of I/O.

May import numpy, msgpack and the standard library only — never zenoh,
rerun, pymunk, threads, wall clocks or a global random generator.
"""
