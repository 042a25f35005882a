"""One exception root for everything sbaes reports to a user.

Each subclass also inherits the builtin it refines, so callers that catch
``ValueError`` or ``OSError`` keep working.  ``InputError`` carries where the
problem is (file, line, key) so the command line can print one precise line.
"""
from __future__ import annotations

from pathlib import Path


class SbaesError(Exception):
    """Root of all errors sbaes raises on purpose."""


class SbaesValueError(SbaesError, ValueError):
    """A value (parameter, argument) is out of its allowed range."""


class InputError(SbaesError, ValueError):
    """Bad user input: a file, a key in it, or a command-line argument.

    Parameters
    ----------
    message:
        What is wrong and what was expected.
    path:
        The file the problem is in, if any.
    line, column:
        1-based position in that file, if known.
    key:
        Dotted key path inside a structured file (``objects.die.size``).
    """

    def __init__(self, message: str, *, path: str | Path | None = None,
                 line: int | None = None, column: int | None = None,
                 key: str | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.column = column
        self.key = key
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ""
        if self.path:
            where = self.path
            if self.line is not None:
                where += f":{self.line}"
                if self.column is not None:
                    where += f":{self.column}"
            where += ": "
        key = f"{self.key}: " if self.key else ""
        return f"{where}{key}{self.message}"


class LogicError(SbaesError, RuntimeError):
    """A clingo program failed to parse, ground or solve."""


class PhysicsError(SbaesError, RuntimeError):
    """The simulation diverged or could not be set up."""


class StoreError(SbaesError, OSError):
    """The sample store or run directory is corrupt, incomplete or belongs to another
    configuration.

    Parameters
    ----------
    message:
        What is wrong.
    path:
        The file or run directory it is about, if any.
    hint:
        What to do about it, in the words of the command line (``--run``, ``--seed``,
        ``--samples``); shown after the message.
    """

    def __init__(self, message: str, *, path: str | Path | None = None,
                 hint: str | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.hint = hint
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return f"{self.message}; {self.hint}" if self.hint else self.message


class NotFittedError(SbaesError, AttributeError):
    """A learner was used before ``fit``."""
