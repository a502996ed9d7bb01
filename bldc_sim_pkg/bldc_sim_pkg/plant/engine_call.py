"""The engine's entry points called with its six structures held in one compiled object.

A call of engine.advance(model, tables, segments, state, work, out, t_stop) from Python
unboxes every field of every structure (about 50 scalars and 25 arrays: ~1.5-2 us, most of
what a zero-length advance costs). EngineArgs holds them once, as a numba StructRef whose
arrays are the plant's own (the same memory: what Python writes into state.duty the engine
reads), so a call unboxes one pointer and a float. A plant rebuilds it when a buffer grows.

numba's cache knows only this file: the wrappers would keep a stale copy of the engine's code
after engine.py changes. Each wrapper is therefore a closure over a hash of engine.py's
source, which numba's cache index includes: a changed engine compiles them afresh.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from numba import njit, types
from numba.experimental import structref

from . import engine as eng

__all__ = ['EngineArgs', 'bind']

FIELDS = ('model', 'tables', 'segments', 'state', 'work', 'out')


@structref.register
class EngineArgsType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class EngineArgs(structref.StructRefProxy):
    """The engine's structures (FIELDS) in one compiled object."""


structref.define_proxy(EngineArgs, EngineArgsType, list(FIELDS))

ENGINE_SOURCE_HASH = int(hashlib.sha256(Path(eng.__file__).read_bytes()).hexdigest()[:15], 16)


def _wrappers(engine_hash: int):
    @njit(cache=True)
    def hold(model, tables, segments, state, work, out):
        return EngineArgs(model, tables, segments, state, work, out)

    @njit(cache=True)
    def advance(held, t_stop):
        engine_hash                      # noqa: B018 (in the cache key: see the module doc)
        return eng.advance(held.model, held.tables, held.segments, held.state, held.work,
                           held.out, t_stop)

    @njit(cache=True)
    def measure(held):
        engine_hash                      # noqa: B018
        eng.measure(held.model, held.tables, held.segments, held.state, held.work, held.out)

    return hold, advance, measure


_hold, _advance, _measure = _wrappers(ENGINE_SOURCE_HASH)


def bind(*structures: Any) -> tuple[EngineArgs, Any, Any]:
    """(held, advance(held, t_stop) -> status, measure(held)) for a plant's six structures
    (FIELDS order): the compiled entry points, called without numba's dispatcher."""
    held = eng.compiled_entry(_hold, *structures)(*structures)
    return (held, eng.compiled_entry(_advance, held, 0.0),
            eng.compiled_entry(_measure, held))
