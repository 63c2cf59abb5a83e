"""Errors a user can cause. The CLI prints ``str(err)`` on one line and exits with status 2.

A message never repeats its input in full: a value quoted in it is cut with :func:`quoted`, and
each part of a :class:`UserError` is cut at :data:`PART_CHARS` whatever it holds (a 10 MB id is
one short line, not 20 MB of stderr or of an import manifest's skip reasons).
"""

from __future__ import annotations

QUOTE_CHARS = 80  # of a quoted value
PART_CHARS = 600  # of each part (what, problem, fix) of a message


def quoted(value: object, limit: int = QUOTE_CHARS) -> str:
    """Return ``repr(value)``, cut to ``limit`` characters with the value's length when longer."""
    text = repr(value)
    if len(text) <= limit:
        return text
    size = len(value) if isinstance(value, (str, bytes, list, tuple, dict)) else len(text)
    unit = "items" if isinstance(value, (list, tuple, dict)) else "characters"
    return f"{text[:limit]}... ({size} {unit})"


def cut(text: str, limit: int = PART_CHARS) -> str:
    """Return ``text`` cut to ``limit`` characters, saying how long it was."""
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


class UserError(Exception):
    """Bad input from the user: names the thing that is wrong and how to fix it.

    ``what`` is the offending thing (a file, an override, a scene id), ``problem`` says what is
    wrong with it, ``fix`` says what to do. Rendered as one line.
    """

    exit_code = 2

    def __init__(self, what: str, problem: str, fix: str = "") -> None:
        self.what, self.problem, self.fix = cut(str(what)), cut(str(problem)), cut(str(fix))
        super().__init__(self.render())

    def __reduce__(self):
        """Return how to rebuild the error in another process (a pool worker's error reaches the
        coordinator intact instead of breaking the pool)."""
        return (_rebuild_user_error, (type(self), self.__dict__.copy()))

    def render(self) -> str:
        msg = f"{self.what}: {self.problem}"
        return f"{msg} ({self.fix})" if self.fix else msg


def _rebuild_user_error(cls: type, state: dict) -> "UserError":
    """Return an instance of ``cls`` (a UserError subclass) carrying ``state`` (see ``__reduce__``)."""
    err = Exception.__new__(cls)
    err.__dict__.update(state)
    Exception.__init__(err, err.render())
    return err


class SceneFormatError(UserError):
    """A scene or house file that does not follow its format; names file, node and field."""

    def __init__(self, file: str, node: str | None, field: str | None, problem: str, fix: str = "") -> None:
        self.file, self.node, self.field = file, node, field
        where = cut(str(file), 300)
        if node is not None:
            where += f": node {quoted(node)}"
        if field is not None:
            where += f": field {quoted(field)}"
        super().__init__(where, problem, fix)


class DiskFullError(UserError):
    """The disk holding a results folder filled up while epog wrote there: one line naming the
    folder and the space left, exit status 1 (the input was fine). Every record written before
    is whole (atomic writes), so the same command, run again once there is room, resumes."""

    exit_code = 1

    def __init__(self, folder: str, free_bytes: int | None) -> None:
        self.folder, self.free_bytes = folder, free_bytes
        free = "unknown" if free_bytes is None else f"{free_bytes} bytes"
        super().__init__(folder, f"the disk is full ({free} free); what was written so far is whole",
                         "free some space, then run the same command again: it resumes where it stopped")

    def __reduce__(self):
        """Return how to rebuild the error in another process."""
        return (type(self), (self.folder, self.free_bytes))
