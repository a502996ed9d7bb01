"""Cost of one call of the engine's hot functions (not a test: prints figures).

Each function is called in a compiled loop on a plant's structures at the rated point, so the
figure is the call itself: what the structures passed as arguments cost (numba increments and
decrements the reference count of every array inside a tuple argument at each call it does
not inline) plus the arithmetic. Run: .venv/bin/python tests/benchmarks/bench_engine_calls.py
"""

from __future__ import annotations

import time

from numba import njit

from bldc_sim_pkg.plant import Plant, PlantOptions, load_params
from bldc_sim_pkg.plant import engine as eng


@njit
def rk4_calls(model, span, legs, state, work, n):
    load = eng.load_setting(state)
    for _ in range(n):
        eng.rk4(model, span, legs, state.modes, load, work.stepper, 0.0, state.y, 1e-9, work.y_end)
    return work.y_end[0]


@njit
def deriv_calls(model, span, legs, state, work, n):
    load = eng.load_setting(state)
    total = 0.0
    for _ in range(n):
        total += eng.deriv(model, span, legs, state.modes, load, 0.0, state.y, work.stepper.dy)
    return total


@njit
def event_function_calls(model, span, legs, state, work, n):
    load = eng.load_setting(state)
    for _ in range(n):
        eng.event_functions(model, span, legs, state.modes, load, 0.0, state.y, work.g_end)
    return work.g_end[0]


def main(calls=200_000, repeats=5):
    params = load_params()
    plant = Plant(params.replace(initial_speed=params.rated_speed), PlantOptions())
    plant.set_duties([1, 0, 0, 0, 0, 1])
    plant.advance(1e-4)
    model, state, work = plant._model, plant._state, plant._work
    _, span, legs = eng.prepare(model, plant._tables, plant.segments, state, work, state.clock[0])
    args = (model, span, legs, state, work)
    for name, loop in (('rk4', rk4_calls), ('deriv', deriv_calls),
                       ('event_functions', event_function_calls)):
        loop(*args, 10)
        best = float('inf')
        for _ in range(repeats):
            started = time.perf_counter()
            loop(*args, calls)
            best = min(best, time.perf_counter() - started)
        print(f'{name:<16}{1e9 * best / calls:8.1f} ns per call (best of {repeats})')


if __name__ == '__main__':
    main()
