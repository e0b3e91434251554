"""The project's small exception tree; each subclasses a builtin."""


class TelehapticError(Exception):
    """Base of every error telehaptic raises on purpose."""


class ConfigError(TelehapticError, ValueError):
    """A configuration or map value is missing, unknown or out of range.

    The message names the file, the key and what is allowed, in one line.
    """


class WireError(TelehapticError, ValueError):
    """Bytes from the network that do not decode to a valid message."""


class StaleMessage(WireError):
    """A valid message that is older than one already accepted."""


class SeqJump(WireError):
    """A valid message whose sequence is further ahead than its sender could have counted:
    a forger's, meant to make the real sender's frames look old."""
