"""Exceptions raised by `anm`.

Two families, kept apart on purpose:

* :class:`InputError` -- the user's system description is wrong (YAML syntax, schema, an
  expression that is not quadratic, an unknown name...).  The message names the file, line or
  equation and says what to do.  The CLI prints it on one line and exits with code 2.
* :class:`ConvergenceError` -- the numbers did not work out (a start point that does not
  converge, a singular Jacobian).  The message gives the residual and what to try.
"""

from __future__ import annotations


class AnmError(Exception):
    """Base class of every error `anm` raises on purpose."""


class InputError(AnmError, ValueError):
    """A system description or an option is invalid.

    Parameters
    ----------
    message:
        What is wrong and what to do about it.
    source:
        File name (or ``"<string>"``) the input came from, if any.
    line:
        1-based line in `source`, if known.
    where:
        A short label of the place in the system (e.g. ``"equation 'v'"``).
    """

    def __init__(self, message: str, *, source: str | None = None, line: int | None = None,
                 where: str | None = None):
        self.message = message
        self.source = source
        self.line = line
        self.where = where
        super().__init__(self._format())

    def _format(self) -> str:
        loc = ""
        if self.source:
            loc = self.source + (f":{self.line}" if self.line else "") + ": "
        elif self.line:
            loc = f"line {self.line}: "
        where = f"{self.where}: " if self.where else ""
        return f"{loc}{where}{self.message}"


class ConvergenceError(AnmError, RuntimeError):
    """A numerical procedure (start point, correction) failed; the message says what to try
    (after the system file, `source`, where there is one)."""

    def __init__(self, message: str, *, source: str | None = None):
        self.message = message
        self.source = source
        super().__init__(f"{source}: {message}" if source else message)
