"""QoS profiles as rosbag2 stores them (no rclpy): dicts with lower-case policy names.

`offered_qos_profiles` is a YAML list of such dicts, in metadata.yaml (version 9) as a list and
in the MCAP channel metadata as the same list dumped to a string. Durations are
`{sec, nsec}`; rosbag2 writes "infinite" as sec 2147483647, nsec 4294967295.
"""

from __future__ import annotations

from typing import Any

import yaml

from .errors import BagError
from .metadata import load_yaml

INFINITE = {'sec': 2147483647, 'nsec': 4294967295}
_ENUMS = {
    'history': ('system_default', 'keep_last', 'keep_all', 'unknown'),
    'reliability': ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available'),
    'durability': ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available'),
    'liveliness': ('system_default', 'automatic', '', 'manual_by_topic', 'unknown',
                   'best_available'),
}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def default_qos(*, reliability: str = 'reliable', durability: str = 'volatile',
                history: str = 'keep_last', depth: int = 10) -> dict[str, Any]:
    return {
        'history': history, 'depth': depth, 'reliability': reliability,
        'durability': durability, 'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
        'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
        'avoid_ros_namespace_conventions': False,
    }


def _duration(value: Any) -> dict[str, int] | None:
    if not isinstance(value, dict):
        return None
    sec, nsec = value.get('sec', 0), value.get('nsec', 0)
    if any(isinstance(v, bool) or not isinstance(v, int) for v in (sec, nsec)):
        return None
    return {'sec': sec, 'nsec': nsec}


def normalize_qos(profile: dict[str, Any]) -> dict[str, Any]:
    """A profile with enum policies as lower-case names (accepts rosbag2's older integers).
    A policy of the wrong type (from a damaged file) keeps its default, and keys that are not
    QoS policies keep only scalar values."""
    out = default_qos()
    for key, value in profile.items():
        if key in _ENUMS:
            if isinstance(value, int) and not isinstance(value, bool):
                names = _ENUMS[key]
                out[key] = names[value] if 0 <= value < len(names) else 'unknown'
            elif isinstance(value, str):
                out[key] = value.lower()
        elif key in _DURATIONS:
            duration = _duration(value)
            if duration is not None:
                out[key] = duration
        elif key == 'depth':
            if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
                out[key] = value
        elif key == 'avoid_ros_namespace_conventions':
            if isinstance(value, bool):
                out[key] = value
        elif isinstance(key, str) and isinstance(value, str | int | float | bool):
            out[key] = value
    return out


def qos_problems(profiles: object, where: str) -> list[str]:
    """What keeps rosbags from reading a topic's offered_qos_profiles in metadata.yaml as
    the channel's (it reads no message of a topic whose profiles differ): each profile a
    mapping with an integer depth, a boolean avoid_ros_namespace_conventions, its durations
    {sec, nsec} of integers, its policies names or numbers."""
    if isinstance(profiles, str):
        try:
            profiles = load_yaml(profiles, where)
        except BagError as exc:
            return [str(exc)]
    if not profiles:
        return []
    if not isinstance(profiles, list):
        return [f'{where} is not a list of profiles']
    out = []
    for k, profile in enumerate(profiles):
        at = f'{where}[{k}]'
        if not isinstance(profile, dict):
            out.append(f'{at} is not a mapping')
            continue
        wrong = [key for key in _ENUMS if key in profile
                 and not isinstance(profile[key], str | int)]
        wrong += [key for key in _DURATIONS if _duration(profile.get(key)) is None
                  or not {'sec', 'nsec'} <= set(profile[key])]
        depth = profile.get('depth')
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
            wrong.append('depth')
        if not isinstance(profile.get('avoid_ros_namespace_conventions'), bool):
            wrong.append('avoid_ros_namespace_conventions')
        if wrong:
            out.append(f'{at}: {", ".join(wrong)} missing or of the wrong type (rosbags '
                       'refuses it)')
    return out


def qos_to_yaml(profiles: list[dict[str, Any]]) -> str:
    """The channel-metadata string form of a list of profiles."""
    return yaml.safe_dump([normalize_qos(p) for p in profiles], default_flow_style=False,
                          sort_keys=False).strip()


def qos_from_yaml(text: str | list | None) -> list[dict[str, Any]]:
    """Profiles from metadata.yaml (a list, or a string at version <= 8) or a channel's
    metadata string; [] for none or unreadable text."""
    if not text:
        return []
    if isinstance(text, str):
        try:
            text = load_yaml(text, 'offered_qos_profiles')
        except BagError:
            return []
    if not isinstance(text, list):
        return []
    return [normalize_qos(p) for p in text if isinstance(p, dict)]
