"""Typed errors. Every refusal of user input names the file, the place in it and what is wrong.

`InputError` and its subclasses are bad input (the command line exits 2); anything else that
escapes is an internal failure (exit 1).
"""

from __future__ import annotations

from collections.abc import Sequence


class DefMoveError(Exception):
    """Base of every error DefMove raises on purpose."""


class InputError(DefMoveError):
    """Bad user input: a file that cannot be read or does not make sense.

    `path` is the file (or None for in-memory data), `where` the place in it (a line number for
    BVH, a JSON path such as ``constraints[2].goals[0].timing`` for a constraint set).
    """

    def __init__(self, message: str, path: str | None = None, where: str | int | None = None):
        self.message = message
        self.path = path
        self.where = where
        super().__init__(self.__str__())

    def __str__(self) -> str:
        parts = [p for p in (self.path, self._where_text()) if p]
        return ": ".join([*parts, self.message])

    def _where_text(self) -> str | None:
        if self.where is None or self.where == "":
            return None
        if isinstance(self.where, int):
            return f"line {self.where}"
        return str(self.where)


class BVHError(InputError):
    """A BVH file that cannot be read. `line` is 1-based (None when the file as a whole is bad)."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        self.line = line
        super().__init__(message, path, line)


class ConstraintSetError(InputError):
    """A constraint set that is invalid, alone or against a clip.

    `json_path` looks like ``constraints[2].goals[0].timing`` ("" for the document itself);
    `suggestions` holds the closest valid names for a misspelt joint.
    """

    def __init__(
        self,
        message: str,
        path: str | None = None,
        json_path: str = "",
        suggestions: Sequence[str] = (),
    ):
        self.json_path = json_path
        self.suggestions = tuple(suggestions)
        if self.suggestions:
            message = f"{message} (did you mean {', '.join(repr(s) for s in self.suggestions)}?)"
        super().__init__(message, path, json_path or None)


class NonFiniteOutputError(InputError):
    """The solve would write a value that is not finite (NaN or an infinity) into the clip or the
    report: the command writes nothing. `where` names the frame and channel, or the report's
    JSON path; `path` the clip (or the report). An input within the limits (docs/limits.md)
    should never get here: the message says so, to be reported."""

    @classmethod
    def of_solve(
        cls, gives: str, clip_path: object, set_path: object, frame: int
    ) -> NonFiniteOutputError:
        """The refusal of an edited clip: "the solve (with `set_path`, when named) gives
        `gives`", at `frame` of the clip file `clip_path` (None: in memory)."""
        with_set = f" with {set_path}" if set_path else ""
        return cls(
            f"the solve{with_set} gives {gives}",
            None if clip_path is None else str(clip_path),
            f"frame {frame}",
        )


class UnitsError(InputError):
    """An unknown unit name, or units that cannot be detected."""


class SolveCancelledError(DefMoveError):
    """Raised inside a solve when its cancel flag was set; the caller discards the result."""
