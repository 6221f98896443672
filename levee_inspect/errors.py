"""Errors the CLI turns into one-line messages and exit codes.

InputError  -> exit 1: a fatal problem with an input file (names the file and the fix).
ConfigError -> exit 2: bad usage, config or pipeline (names the file, the key and what is allowed).
FrameSkip   -> not fatal: raised inside a frame/file reader; the caller records the skip
               with its reason in run.json and goes on with the rest of the flight.
"""

from __future__ import annotations


class LeveeError(Exception):
    """Base class: message is one line, meant for the user."""

    exit_code = 1

    def __init__(self, message: str, path: str | None = None, hint: str | None = None):
        self.path = str(path) if path is not None else None
        self.hint = hint
        self.message = message
        super().__init__(self.one_line())

    def one_line(self) -> str:
        parts = []
        if self.path:
            parts.append(f"{self.path}:")
        parts.append(self.message)
        if self.hint:
            parts.append(f"({self.hint})")
        return " ".join(parts).replace("\n", " ")


class InputError(LeveeError):
    exit_code = 1


class ConfigError(LeveeError):
    exit_code = 2


class FrameSkip(LeveeError):
    """A recoverable problem with one frame or file: skip it and record why."""

    exit_code = 1


def describe_unexpected(exc: BaseException) -> str:
    """One line for an exception that is not a LeveeError (a bug or an input nobody foresaw):
    its type, its text on one line, and where it was raised (file:line)."""
    where = ""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    if tb is not None:
        where = f" (at {tb.tb_frame.f_code.co_filename.rsplit('/', 1)[-1]}:{tb.tb_lineno})"
    text = " ".join(str(exc).split())[:300]  # one line, whatever the exception's text holds
    return f"{type(exc).__name__}: {text}{where}"
