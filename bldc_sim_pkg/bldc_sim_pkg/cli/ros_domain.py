"""A ROS domain of a run's own: a ROS_DOMAIN_ID no other run on this machine holds, discovery
on this host only. bldc_demo runs its drives in one, and the tests run theirs in one, so no
leftover process or neighbour's drive can answer their stops.

A domain is held by an exclusive lock on a file per id in the system's temp folder, for as long
as this process lives, and as long as any child it hands `held_lock_fds()` to (so a domain a
run's last process still uses is not handed out again). Standard library only.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

# Fast DDS maps a domain to UDP ports 7400 + 250 * id + ...; ids up to 101 stay below the Linux
# ephemeral port range. 0, the default every other ROS process uses, is never handed out.
DOMAIN_IDS = range(1, 102)
LOCAL_DISCOVERY = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
_held: dict[int, int] = {}           # domain id -> the locked file's descriptor


class NoFreeDomainError(RuntimeError):
    """Every domain id is held by another run."""


def lock_path(domain: int) -> Path:
    return Path(tempfile.gettempdir()) / f'bldc-ros-domain-{domain}.lock'


def reserve_domain(avoid: Iterable[int] = ()) -> int:
    """A domain id newly reserved for this process (none it holds already, none of `avoid`,
    e.g. the id the environment names, where a user's own drive may run)."""
    skip = set(avoid) | set(_held)
    for domain in DOMAIN_IDS:
        if domain in skip:
            continue
        fd = os.open(lock_path(domain), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _held[domain] = fd           # kept open: the lock lasts as long as this process
        return domain
    raise NoFreeDomainError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} is '
                       'held by another run on this machine')


def held_domains() -> list[int]:
    """The domain ids this process holds, in the order it reserved them."""
    return list(_held)


def held_lock_fds() -> tuple[int, ...]:
    """The locks' descriptors, for Popen(pass_fds=...): a child holding them keeps the domains
    reserved after this process is gone."""
    return tuple(_held.values())


def environment_domain() -> int | None:
    """The ROS_DOMAIN_ID the environment names, if it names a valid one."""
    text = os.environ.get('ROS_DOMAIN_ID', '').strip()
    return int(text) if text.isdigit() else None


def domain_env(domain: int, base: dict[str, str] | None = None) -> dict[str, str]:
    """`base` (os.environ) with ROS_DOMAIN_ID `domain` and discovery on this host only."""
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain)
    env.update(LOCAL_DISCOVERY)
    return env
