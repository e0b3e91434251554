"""telehaptic: shared-control haptic teleoperation over a delayed network."""

__version__ = "0.1.0"
