"""A virtual gamepad inside SDL itself (SDL_JoystickAttachVirtualEx, SDL >= 2.24), for tests:
no gamepad can be plugged into these machines and the kernel has no uinput, but SDL can
attach a device of its own that pygame then sees like any other. Its stick follows a
script, read on each of SDL's joystick updates (one per `pygame.event.pump()`, so one per
control tick of the console), and the rumble SDL plays on it is recorded: the test reads
the force the person would feel at the device's end of SDL, not at ours.

Through ctypes on the very SDL library pygame loaded (its wheel bundles it), so the device
lives in the SDL instance that telehaptic.person.gamepad reads.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Callable

U16, U32 = ctypes.c_uint16, ctypes.c_uint32
UPDATE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
RUMBLE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, U16, U16)
JOYSTICK_TYPE_GAMECONTROLLER = 1
AXIS_MAX = 32767


class _Desc(ctypes.Structure):
    """SDL_VirtualJoystickDesc, version 1 (SDL_joystick.h, SDL 2.24 ... 2.30)."""

    _fields_ = [
        ("version", U16),
        ("type", U16),
        ("naxes", U16),
        ("nbuttons", U16),
        ("nhats", U16),
        ("vendor_id", U16),
        ("product_id", U16),
        ("padding", U16),
        ("button_mask", U32),
        ("axis_mask", U32),
        ("name", ctypes.c_char_p),
        ("userdata", ctypes.c_void_p),
        ("Update", UPDATE),
        ("SetPlayerIndex", ctypes.c_void_p),
        ("Rumble", RUMBLE),
        ("RumbleTriggers", ctypes.c_void_p),
        ("SetLED", ctypes.c_void_p),
        ("SendEffect", ctypes.c_void_p),
    ]


def _sdl() -> ctypes.CDLL:
    import pygame

    libs = os.path.join(os.path.dirname(pygame.__file__), os.pardir, "pygame.libs")
    found = sorted(glob.glob(os.path.join(libs, "libSDL2-*.so*")))
    sdl = ctypes.CDLL(found[0] if found else "libSDL2-2.0.so.0")
    sdl.SDL_JoystickAttachVirtualEx.restype = ctypes.c_int
    sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
    sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    sdl.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
    sdl.SDL_GetError.restype = ctypes.c_char_p
    return sdl


class VirtualGamepad:
    """A two-stick gamepad with rumble whose left stick is `stick(update_number)` ->
    (x, y) in [-1, 1] (SDL's axes: y grows downwards) and whose rumble is recorded as
    (update_number, low, high) in `rumbles`."""

    NAME = b"telehaptic virtual gamepad"

    def __init__(self, stick: Callable[[int], tuple[float, float]]) -> None:
        import pygame

        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        pygame.display.init()
        pygame.joystick.init()
        self.stick = stick
        self.updates = 0
        self.rumbles: list[tuple[int, int, int]] = []
        self._sdl = _sdl()
        self._joystick: int | None = None  # SDL updates the device while it is being opened: not yet ours
        # the callbacks must outlive the device: kept on self
        self._update = UPDATE(self._on_update)
        self._rumble = RUMBLE(self._on_rumble)
        desc = _Desc(
            version=1, type=JOYSTICK_TYPE_GAMECONTROLLER, naxes=6, nbuttons=15, name=self.NAME,
            Update=self._update, Rumble=self._rumble,
        )  # fmt: skip
        index = self._sdl.SDL_JoystickAttachVirtualEx(ctypes.byref(desc))
        if index < 0:
            raise RuntimeError(f"SDL could not attach a virtual gamepad: {self._sdl.SDL_GetError().decode()}")
        self._joystick = self._sdl.SDL_JoystickOpen(index)

    def _on_update(self, _userdata: int) -> None:
        if self._joystick is None:
            return
        x, y = self.stick(self.updates)
        self.updates += 1
        for axis, value in ((0, x), (1, y)):
            position = int(round(max(-1.0, min(1.0, value)) * AXIS_MAX))
            self._sdl.SDL_JoystickSetVirtualAxis(self._joystick, axis, position)

    def _on_rumble(self, _userdata: int, low: int, high: int) -> int:
        self.rumbles.append((self.updates, low, high))
        return 0
