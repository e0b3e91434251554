"""A person with a gamepad: the left stick drives, the felt force rumbles.

Read through SDL (pygame, the `gamepad` extra: `pip install 'telehaptic[gamepad]'`),
which sees any gamepad or joystick the OS does, without a display (SDL's dummy video
driver: it works over SSH). The terminal panel and the keys stay as with the keyboard
(q, Ctrl-C quit; the robot stops first): `GamepadConsole` is the keyboard's Console
with the stick as the hand. The felt force F_m is played as rumble where the device
has it (SDL's rumble; strength |F_m| against the panel's full scale). What the stick
means is master.keys.stick_input; the hand it drives is master.operators.Person.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from telehaptic.common.errors import ConfigError
from telehaptic.master.keys import rumble_strength, stick_input
from telehaptic.master.operators import HandInput
from telehaptic.person.keyboard import Console, PanelView

DEADZONE = 0.12  # a resting stick's drift, of full tilt
RUMBLE_MS = 250  # each rumble lasts a little longer than the panel's period: no gaps


def open_gamepad() -> Any:
    """The first gamepad SDL sees, or one line saying why there is none."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # events without a display
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame  # the `gamepad` extra: an optional dependency, said in one line when missing
    except ImportError:
        raise ConfigError("--operator gamepad: pygame is not installed: pip install 'telehaptic[gamepad]'") from None
    pygame.display.init()
    pygame.joystick.init()
    if pygame.joystick.get_count() == 0:
        pygame.quit()
        raise ConfigError(
            "--operator gamepad: no gamepad found (SDL sees none): plug one in, or use --operator keyboard"
        )
    pad = pygame.joystick.Joystick(0)
    pad.init()
    return pad


class GamepadConsole(Console):
    """The keyboard's console (panel, q, Ctrl-C), with the stick as the hand."""

    def __init__(self, deadman_s: float, pad: Any, **kw: Any) -> None:
        super().__init__(deadman_s, **kw)
        self.pad = pad
        self.name = f"{pad.get_name()}"

    def hand(self, now_s: float) -> HandInput:
        import pygame  # optional (open_gamepad found it): loaded only with a gamepad

        keys = super().hand(now_s)  # the keys still quit
        pygame.event.pump()
        if self.quitting:
            return HandInput()
        stick = stick_input(self.pad.get_axis(0), self.pad.get_axis(1), DEADZONE)
        return stick if stick != HandInput() else keys

    def show(self, view_of: Callable[[], PanelView], now_s: float) -> PanelView | None:
        view = super().show(view_of, now_s)
        if view is not None:
            strength = rumble_strength(view.force_m_n, view.full_scale_n)
            if strength > 0.02:
                self.pad.rumble(strength, strength, RUMBLE_MS)  # False on a pad without rumble: fine
            else:
                self.pad.stop_rumble()
        return view

    def __exit__(self, *exc: object) -> None:
        import pygame  # optional (open_gamepad found it): loaded only with a gamepad

        self.pad.stop_rumble()
        pygame.quit()
        super().__exit__(*exc)
