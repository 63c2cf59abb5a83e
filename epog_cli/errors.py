"""Errors a user can cause. The CLI prints ``str(err)`` on one line and exits with status 2."""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user: names the thing that is wrong and how to fix it.

    ``what`` is the offending thing (a file, an override, a scene id), ``problem`` says what is
    wrong with it, ``fix`` says what to do. Rendered as one line.
    """

    exit_code = 2

    def __init__(self, what: str, problem: str, fix: str = "") -> None:
        self.what, self.problem, self.fix = what, problem, fix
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
        where = file
        if node is not None:
            where += f": node {node!r}"
        if field is not None:
            where += f": field {field!r}"
        super().__init__(where, problem, fix)
