"""The plant calls its engine through one compiled object holding the plant's structures."""

import hashlib
from pathlib import Path

from bldc_sim_pkg.plant import Plant, PlantOptions, engine_call, load_params
from bldc_sim_pkg.plant import engine as eng


def test_the_engine_is_called_through_one_held_object_keyed_on_the_engine_source():
    # engine_call's wrappers link a copy of the engine's code into numba's cache, which only
    # knows engine_call.py: each carries a hash of engine.py's source in its closure, which
    # numba's cache index includes, so a changed engine compiles them afresh.
    source_hash = int(hashlib.sha256(Path(eng.__file__).read_bytes()).hexdigest()[:15], 16)
    for wrapper in (engine_call._advance, engine_call._measure):
        cells = [c.cell_contents for c in wrapper.py_func.__closure__]
        assert source_hash in cells, wrapper
    # The held structures are the plant's own arrays: what Python writes, the engine reads.
    plant = Plant(load_params(initial_speed=100.0), PlantOptions(stop_at_hall_edges=False))
    plant.set_duties((1.0, 0.0, 0.0, 0.0, 0.0, 1.0))           # Q1 (A+) and Q6 (B-) on
    assert list(plant._state.duty) == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]   # engine order
    m = plant.advance(1e-4)
    assert m.t == plant.t == plant._state.clock[0] == 1e-4
    assert m.ia > 0.0 > m.ib and m.ic == 0.0            # from A into B, C floating
