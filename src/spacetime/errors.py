"""Errors a user can act on. Their messages are part of the API and are asserted in tests."""

from __future__ import annotations


class SpacetimeError(Exception):
    """Base class of every error Spacetime raises on purpose."""


class SceneError(SpacetimeError):
    """A scene (file or Python description) is malformed.

    Names the file, the key (a dotted path such as ``constraint[2].at``) and what was expected.
    """

    def __init__(self, key: str, expected: str, got: object = None, *, file: str | None = None):
        self.file = file
        self.key = key
        self.expected = expected
        self.got = got
        super().__init__(self._message())

    def _message(self) -> str:
        where = f"{self.file}: " if self.file else ""
        got = "" if self.got is None else f", got {self.got!r}"
        return f"{where}{self.key}: expected {self.expected}{got}"

    def in_file(self, file: str) -> "SceneError":
        """The same error, located in ``file``."""
        return SceneError(self.key, self.expected, self.got, file=file)


class MotionError(SceneError, ValueError):
    """A motion file (``motion.json``) is unreadable or malformed.

    Names the file, the key (``q``, ``solver.iterations``, ``bodies.base.position``) and what was expected.
    A ValueError too: code that reads a motion where a value is expected (``init = "motion.json"``) can
    catch it as one.
    """

    def in_file(self, file: str) -> "MotionError":
        return MotionError(self.key, self.expected, self.got, file=file)
