"""The parser's parts that are not a command: the help's format, one-line errors, the
version action and the number types (telehaptic/cli/parser.py builds the commands)."""

from __future__ import annotations

import argparse
from typing import NoReturn

from telehaptic.files import UsageError


class Help(argparse.RawDescriptionHelpFormatter):
    """Each option's default in its help, where it has one worth saying; the examples
    (the epilog) as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False
            or default == []
            or default == argparse.SUPPRESS
            or not action.option_strings
            or isinstance(action, argparse._CountAction)
        ):
            return text
        return f"{text} (default: {default})" if text else f"default: {default}"


class Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", Help)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:  # one line, not usage + error
        raise UsageError(f"{self.prog}: {message}")


class VersionAction(argparse.Action):
    """The package's and the wire's version, looked up when asked: a third of numpy's import."""

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> NoReturn:
        from importlib.metadata import PackageNotFoundError, version

        from telehaptic.common.wire import VERSION

        try:
            package = version("telehaptic")
        except PackageNotFoundError:  # run from a source tree that was never installed
            package = "unknown"
        print(f"telehaptic {package} (wire protocol {VERSION})")
        parser.exit()


def float_arg(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def int_arg(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
