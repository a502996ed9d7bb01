"""Runs from bags: the plant node's telemetry batches and the two nodes' descriptions.

A bag of one drive holds (relative to the drive's namespace):
- `telemetry` (bldc_interfaces/Telemetry batches, a column per quantity; the legacy
  Float64MultiArray batches of older recordings too) — the 20 kHz samples;
- `plant_description` and `commutator_description` (std_msgs/String, JSON, which YAML reads,
  transient-local, republished on change): the parameters the run was made with;
- `/diagnostics` (diagnostic_msgs/DiagnosticArray), where the nodes' last status says what
  they counted (stops, round trips, saturated commutations, faults).
The analysis reads them through the bag reader and the interface's codecs, so it needs no
ROS.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bldc_commutator_pkg.interface import legacy
from bldc_commutator_pkg.interface.cdr import CdrError, codec
from bldc_commutator_pkg.interface.wire import (
    COMMUTATOR_DESCRIPTION,
    PLANT_DESCRIPTION,
    TELEMETRY_TYPE,
)

from ..bag import BagError, open_bag
from ..bag.drive_runs import DIAGNOSTICS, DriveRun, drive_runs, last_statuses
from .runs import Run, RunError

TELEMETRY = 'telemetry'
TELEMETRY_TYPES = (TELEMETRY_TYPE, legacy.FLOAT64_MULTIARRAY)
STRING = codec('std_msgs/msg/String')


def _topic(topics: dict[str, Any], name: str, namespace: str | None, source: str) -> str | None:
    """The one topic called `name` (under `namespace` if given), or None."""
    if namespace is not None:
        full = f'{namespace.rstrip("/")}/{name}'
        return full if full in topics else None
    found = [t for t in topics if t == f'/{name}' or t.endswith(f'/{name}')]
    if len(found) > 1:
        raise RunError(f'{source}: {len(found)} {name} topics ({", ".join(sorted(found))}); '
                       f'say which drive with a namespace')
    return found[0] if found else None


def _decoded(decode: Callable[[bytes, str], Any], message: Any, source: str) -> Any:
    """A recorded message decoded; RunError naming the bag if it is not what it should be."""
    try:
        return decode(message.data, message.topic)
    except CdrError as exc:
        raise RunError(f'{source}: {exc}') from None


def _description(bag: Any, topic: str | None, source: str) -> dict[str, Any]:
    """The last description on `topic` (a node republishes it when it changes)."""
    document: Any = {}
    if topic is None:
        return {}
    for message in bag.messages([topic]):
        text = _decoded(STRING.decode, message, source).data
        try:
            document = yaml.safe_load(text)
        except (yaml.YAMLError, RecursionError, ValueError, TypeError) as exc:
            first = ' '.join(str(exc).split())[:120]
            raise RunError(f'{source}: {topic} is not YAML: {first}') from None
    return document if isinstance(document, dict) else {}


def drive_run(bag: Any, telemetry: str, source: str) -> DriveRun | None:
    """The run of the drive whose telemetry is analysed, as the bag tells it; RunError if
    its lock-step topics had more than one publisher (two drives or runs mixed)."""
    namespace = telemetry[:-len(TELEMETRY) - 1]
    drive = next((d for d in drive_runs(bag, bag.info().recorded, source)
                  if d.namespace == namespace), None)
    if drive is not None and drive.mixed():
        raise RunError(f'{source}: {drive.mixed()[0]}; a comparison needs one run of one drive')
    return drive


def run_from_bag(path: str | Path, *, label: str | None = None,
                 namespace: str | None = None) -> Run:
    """The run recorded in a bag (a bag directory or a bare .mcap)."""
    source = str(path)
    bag = open_bag(path)
    bag.require_complete()
    topics = bag.topics
    telemetry = _topic(topics, TELEMETRY, namespace, source)
    if telemetry is None:
        raise RunError(f'{source}: no torque data: the bag has no {TELEMETRY} topic (topics: '
                       f'{", ".join(sorted(topics)) or "none"})')
    msgtype = topics[telemetry].type
    if msgtype not in TELEMETRY_TYPES:
        raise RunError(f'{source}: {telemetry} is {msgtype}, not {TELEMETRY_TYPE}')
    drive = drive_run(bag, telemetry, source)
    columns, blocks = None, []
    for message in bag.messages([telemetry]):
        names, block = _decoded(lambda raw, topic: legacy.read_telemetry(msgtype, raw, topic),
                                message, source)
        if columns is None:
            columns = names
        elif names != columns:
            raise RunError(f'{source}: {telemetry} changes its columns mid-run')
        blocks.append(block)
    if columns is None or not blocks:
        raise RunError(f'{source}: no torque data: {telemetry} holds no samples')
    data = np.concatenate(blocks)
    table = {name: data[:, j] for j, name in enumerate(columns)}
    if 'hall_code' in table:
        table['hall_code'] = table['hall_code'].astype(np.int64)
    plant = _description(bag, _topic(topics, PLANT_DESCRIPTION, namespace, source), source)
    commutator = _description(bag, _topic(topics, COMMUTATOR_DESCRIPTION, namespace, source),
                              source)
    params = plant.get('parameters')
    if not isinstance(params, dict):
        raise RunError(f'{source}: no {PLANT_DESCRIPTION}: the motor of the run is unknown')
    described = commutator.get('parameters')
    mode = described.get('hall_count') if isinstance(described, dict) else None
    if mode not in (3, 6):
        raise RunError(f'{source}: no {COMMUTATOR_DESCRIPTION}: the commutation mode is unknown')
    options = plant.get('options')
    options = options if isinstance(options, dict) else {}
    carrier = options.get('carrier_hz') if options.get('pwm') == 'switching' else None
    return Run(label=label or f'{mode}-Hall', columns=table, params=params, hall_count=mode,
               source=source, carrier_hz=carrier,
               speed_setpoint=commutator.get('speed_setpoint'),
               notes={'plant': plant, 'commutator': commutator,
                      'status': last_statuses(bag, namespace, source),
                      'partial': drive.partial() if drive is not None else []})


__all__ = ['DIAGNOSTICS', 'BagError', 'last_statuses', 'run_from_bag']
