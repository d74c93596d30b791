"""Extension points by name: a Registry maps the names a case file may give for one kind of
part (an electrostatics backend, a contact law, an output writer) to their implementations.

The case models validate a name against its registry, so an unknown name is a case error
that lists the registered ones, and the tests are parametrised over every registered entry,
so a new entry is tested as soon as it is registered. Registries and their built-in entries
live in light modules (no numba, h5py or scipy at import time), so that a bad case fails
before the numerical modules load. How to add an entry of each kind: docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

Entry = TypeVar("Entry")


class Registry(Generic[Entry]):
    """Names -> entries of one kind, in registration order.

    kind: what an entry is, for messages ("electrostatics backend"); key: the case key that
    names one ("electrostatics.backend"); extra_names: names the key accepts besides the
    entries (such as "auto", which picks an entry)."""

    def __init__(self, kind: str, key: str, extra_names: tuple[str, ...] = ()):
        self.kind = kind
        self.key = key
        self.extra_names = extra_names
        self._entries: dict[str, Entry] = {}

    def register(self, name: str, entry: Entry) -> Entry:
        """Add `entry` under `name` (ValueError if the name is taken); returns the entry."""
        if name in self._entries or name in self.extra_names:
            raise ValueError(f"a {self.kind} named {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove an entry (tests that register one take it out again)."""
        del self._entries[name]

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._entries)

    def allowed(self) -> tuple[str, ...]:
        """Every name the case key accepts: the extra names, then the registered ones."""
        return self.extra_names + self.names()

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __getitem__(self, name: str) -> Entry:
        """The entry of a registered name; ValueError (the check's message) otherwise."""
        self.check(name)
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def items(self):
        return self._entries.items()

    def check(self, name: str) -> str:
        """`name` if the key accepts it, else ValueError naming the allowed values (case
        models call this from their validators, which turns it into a case error)."""
        if name in self._entries or name in self.extra_names:
            return name
        allowed = ", ".join(repr(n) for n in self.allowed())
        raise ValueError(f"unknown {self.kind} {name!r}; the allowed names are {allowed}")
