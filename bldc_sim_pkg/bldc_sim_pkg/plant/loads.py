"""Load models, one registry entry each: name, engine code, parameters, time events, torque.

The torque functions live in the engine (compiled with it); a new load is an entry here, its
code and torque function in engine.py and a branch in engine.load_torque.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import engine as eng


@dataclass(frozen=True)
class LoadModel:
    name: str
    code: int                         # engine.LOAD_*
    parameters: tuple[str, ...]       # the PlantParams it reads
    time_events: tuple[str, ...]      # parameters that are times where its torque changes
    torque: Callable                  # engine function (model, state, t0, w) -> N*m
    speed_imposed: bool = False       # it holds the speed (the shaft takes any torque)


LOADS: tuple[LoadModel, ...] = (
    LoadModel('constant', eng.LOAD_CONSTANT, ('load_torque',), (), eng.constant_load_torque),
    LoadModel('step', eng.LOAD_STEP, ('load_torque', 'load_step_torque', 'load_step_time'),
              ('load_step_time',), eng.step_load_torque),
    LoadModel('fan', eng.LOAD_FAN, ('fan_coefficient',), (), eng.fan_load_torque),
    LoadModel('fixed_speed', eng.LOAD_FIXED_SPEED, ('fixed_speed',), (),
              eng.fixed_speed_load_torque, speed_imposed=True),
)
LOADS_BY_NAME = {load.name: load for load in LOADS}
LOAD_MODES = tuple(load.name for load in LOADS)
