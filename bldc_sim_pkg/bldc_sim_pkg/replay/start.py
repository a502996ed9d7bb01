"""The parameters a replayed commutator starts from: the recorded description's, then the
user's overrides, each checked by the commutator node's specs. No rclpy."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from typing import Any

from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS
from bldc_commutator_pkg.interface.specs import ParameterError, check_mapping


def close_names(name: str) -> str:
    near = difflib.get_close_matches(name, list(COMMUTATOR_PARAMETER_SPECS), n=3)
    return f' (did you mean {" or ".join(near)}?)' if near else ''


def check_overrides(values: Iterable[tuple[str, Any, str]]) -> dict[str, Any]:
    """Checked parameter values (name, value, where it came from), as the node checks them:
    an unknown name, a value of the wrong type or out of its spec's range is a
    ParameterError naming it."""
    checked: dict[str, Any] = {}
    for name, value, source in values:
        spec = COMMUTATOR_PARAMETER_SPECS.get(name)
        if spec is None:
            raise ParameterError(f'{source}: unknown parameter {name!r}{close_names(name)}; '
                                 'the commutator node declares: '
                                 + ', '.join(COMMUTATOR_PARAMETER_SPECS))
        checked[name] = spec.check(value, source)
    return checked


def starting_values(description: Mapping[str, Any], overrides: Mapping[str, Any],
                    source: str) -> dict[str, Any]:
    """Every parameter of the commutator node: the recorded description's (its parameters,
    current_loop_in_plant and the set-point in force), then the overrides, the node's
    defaults for the rest (the node's own parameters the description does not carry:
    pretorque, prediction_depth, ...)."""
    recorded = dict(description['parameters'])
    for name in ('current_loop_in_plant', 'speed_setpoint', 'torque_setpoint'):
        if description.get(name) is not None:
            recorded[name] = description[name]
    values = {name: spec.default for name, spec in COMMUTATOR_PARAMETER_SPECS.items()}
    values.update(check_mapping(COMMUTATOR_PARAMETER_SPECS, recorded,
                                source=f'{source}: the recorded commutator_description',
                                require_all=False))
    values.update(overrides)
    return values
