"""A quick copy of the control parts' running state, for Commutator.predict, which runs an
update and puts everything back.

Each part names the attributes its updates change (RUNNING; the containers among them,
changed in place, also in RUNNING_CONTAINERS) and the ones they never change (SETTINGS: set
at construction, reset or retune). A `Snapshots` of a set of parts reads the running ones by
name and gives the live parts fresh copies of their containers, so the updates after it
leave the copy untouched; `put_back` sets them again. About 5 us for a whole commutator,
where the checked state()/restore() pairs of the typed state message take about 50 us: a
prediction is made several times per round trip. tests/commutator/test_snapshot.py checks
that RUNNING and SETTINGS together name every attribute of each part, so a new one cannot be
missed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from operator import attrgetter
from typing import Any

Names = tuple[str, ...]


def _setter(names: Names) -> Callable[[Any, tuple[Any, ...]], None]:
    """`put(part, values)`: one assignment of the named attributes, generated once per set
    of names (a loop of setattr costs half as much again)."""
    if not all(name.isidentifier() for name in names):
        raise ValueError(f'not attribute names: {names!r}')
    space: dict[str, Any] = {}
    exec(f'def put(part, values):\n    {", ".join(f"part.{n}" for n in names)}, = values\n',
         space)
    return space['put']


class Snapshots:
    """Snapshots of the running state of `parts`: (part, its RUNNING names, its
    RUNNING_CONTAINERS)."""

    def __init__(self, parts: Iterable[tuple[Any, Names, Names]]) -> None:
        self._parts = [(part, attrgetter(*names) if len(names) > 1 else
                        (lambda p, n=names[0]: (getattr(p, n),)), containers, _setter(names))
                       for part, names, containers in parts]

    def take(self) -> list[tuple[Any, ...]]:
        saved = []
        for part, get, containers, _ in self._parts:
            saved.append(get(part))
            for name in containers:
                setattr(part, name, getattr(part, name).copy())
        return saved

    def put_back(self, saved: list[tuple[Any, ...]]) -> None:
        """The parts' running attributes as `take` found them (at most once per take)."""
        for (part, _, _, put), values in zip(self._parts, saved, strict=True):
            put(part, values)
