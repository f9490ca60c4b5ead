"""Named choices in one place: a small registry of frozen records, keyed by name.

Every user-facing choice (an inclusion test, an extension method, a criterion, a score) is a
:class:`Registry` of records. The valid names, the error on a bad name and the help text all come
from it, so a new entry is added once and every front end (CLI choices, settings validation,
database parameters) sees it::

    SCORES = Registry("score")

    @dataclass(frozen=True)
    class Score:
        name: str
        summary: str

    SCORES.add(Score("volume", "product of the region sizes"))
    SCORES.check("volume")      # -> "volume"; InvalidParameterError naming the valid ones otherwise
    SCORES.names                # -> ("volume",)

A record is any object with a ``name`` attribute (typically a frozen dataclass that also says what
the entry promises, e.g. whether an inclusion test is sound).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, Protocol, TypeVar

from .errors import InvalidParameterError

__all__ = ["Registry"]


class _Named(Protocol):
    name: str


T = TypeVar("T", bound=_Named)


class Registry(Generic[T]):
    """Records keyed by name, in registration order.

    Args:
        kind: what an entry is, in words (``"inclusion test"``): used in error messages.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T] = {}

    def add(self, record: T) -> T:
        """Register ``record`` under ``record.name``; returns it (usable as a decorator).

        Raises:
            ValueError: the name is already taken (a programming error, not a user's).
        """
        name = record.name
        if name in self._entries:
            raise ValueError(f"{self.kind} '{name}' is registered twice")
        self._entries[name] = record
        return record

    @property
    def names(self) -> tuple[str, ...]:
        """Registered names, in registration order."""
        return tuple(self._entries)

    def check(self, name) -> str:
        """``name`` if it is registered.

        Raises:
            InvalidParameterError: unknown name; the message lists the valid ones.
        """
        if not isinstance(name, str) or name not in self._entries:
            raise InvalidParameterError(f"unknown {self.kind} '{name}': use one of {', '.join(self._entries)}")
        return name

    def get(self, name) -> T:
        """The record named ``name`` (validated as in :meth:`check`)."""
        return self._entries[self.check(name)]

    def help(self) -> str:
        """One line per entry, ``name: summary`` (for CLI help), when records carry a ``summary``."""
        return "; ".join(f"{r.name}: {getattr(r, 'summary', '')}".rstrip(": ") for r in self._entries.values())

    def __contains__(self, name) -> bool:
        return isinstance(name, str) and name in self._entries

    def __iter__(self) -> Iterator[T]:
        return iter(self._entries.values())

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._entries)})"
