"""A test network of two "hosts" on one machine: two Linux network namespaces and a veth pair.

`TwoHostNetwork(domain)` builds, for the ROS_DOMAIN_ID a test run reserved
(`ros_isolation.ros_domain()`), the namespaces `bldc<domain>a` and `bldc<domain>b`, joined by
the veth pair `bldc<domain>a` / `bldc<domain>b` (one end in each; no name in the machine's own
namespace), with the addresses 10.231.<domain>.1/24 and .2/24, both ends and both loopbacks
up, and waits until the link runs (`wait_running`: a node started earlier would never see
across it). The subnet and the names come from the reserved domain, which no other test run
on the machine holds, so two runs never collide; leftovers of a killed run that held the same
domain are deleted first. Leaving the with-block (or `teardown()`) deletes both namespaces,
which deletes the veth pair with them, whatever happened in the test.

`host.argv(command)` runs a command inside a namespace (`ip netns exec NAME ...`, which execs
the command: the child's PID is the command's own, so `Processes` stops it by PID);
`network.env()` is the test environment for such processes: the reserved ROS_DOMAIN_ID,
`FASTDDS_BUILTIN_TRANSPORTS=UDPv4` (no shared-memory transport, which Fast DDS uses between
processes it takes for one host: only the veth can carry the data; with the default transports
it crossed the veth here too, and stopped with the link down) and
`ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET` (LOCALHOST would keep discovery on each namespace's own
loopback). `network.link(up)` takes the link down (both ends) and up again.

Where the machine does not allow it (no `ip` command, not root, or a step refused, as in an
unprivileged container), `unavailable_reason()` or `build()` says exactly why
(`NetnsUnavailableError`), and the tests skip with that reason.

(A uniquely named module rather than a conftest.py, so it cannot clash with other test dirs.)
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from dataclasses import dataclass

from ros_isolation import ros_env  # noqa: E402

__all__ = ['Host', 'NetnsUnavailableError', 'TwoHostNetwork', 'ip_command', 'unavailable_reason']

# `ip` lives in /usr/sbin or /sbin, which a non-root PATH may lack.
_IP_DIRS = ('/usr/sbin', '/sbin', '/usr/bin', '/bin')
TIMEOUT = 30.0          # seconds for one `ip` command (they take milliseconds)
RUNNING_TIMEOUT = 30.0  # seconds for a link that was set up to be running (about 1 s)


class NetnsUnavailableError(Exception):
    """This machine cannot build the test network; str() is the reason."""


def ip_command() -> str | None:
    """The path of the `ip` program (iproute2), or None."""
    path = os.environ.get('PATH', '') + os.pathsep + os.pathsep.join(_IP_DIRS)
    return shutil.which('ip', path=path)


def unavailable_reason() -> str | None:
    """Why network namespaces cannot be built here (before trying), or None."""
    if ip_command() is None:
        return ('no `ip` command on this machine (the Debian package iproute2: '
                'apt-get install -y iproute2)')
    if os.geteuid() != 0:
        return (f'network namespaces need root (ip netns add, ip link add): running as uid '
                f'{os.geteuid()}')
    return None


@dataclass(frozen=True)
class Host:
    """One side of the test network: its namespace, veth end and address."""
    netns: str
    ifname: str
    address: str                 # without the prefix length
    ip: str                      # the `ip` program

    def argv(self, command: list[str]) -> list[str]:
        """`command` run inside this host's namespace."""
        return [self.ip, 'netns', 'exec', self.netns, *command]


class TwoHostNetwork:
    """Two network namespaces joined by a veth pair, on a subnet of the run's ROS domain."""

    def __init__(self, domain: int) -> None:
        if not 1 <= domain <= 254:
            raise ValueError(f'domain {domain}: the subnet 10.231.<domain>.0/24 needs 1..254')
        self.domain = domain
        ip = ip_command() or 'ip'
        self.ip = ip
        self.subnet = f'10.231.{domain}.0/24'
        self.a = Host(f'bldc{domain}a', f'bldc{domain}a', f'10.231.{domain}.1', ip)
        self.b = Host(f'bldc{domain}b', f'bldc{domain}b', f'10.231.{domain}.2', ip)

    @property
    def hosts(self) -> tuple[Host, Host]:
        return self.a, self.b

    # -- building and tearing down ---------------------------------------------------------
    def _ip(self, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        result = subprocess.run([self.ip, *args], capture_output=True, text=True,
                                timeout=TIMEOUT, check=False)
        if check and result.returncode != 0:
            raise NetnsUnavailableError(
                f'`ip {" ".join(args)}` failed (exit {result.returncode}): '
                f'{(result.stderr or result.stdout).strip()}')
        return result

    def existing(self) -> list[str]:
        """This network's namespaces that exist now."""
        listed = self._ip('netns', 'list', check=False).stdout.split('\n')
        names = {line.split()[0] for line in listed if line.strip()}
        return [h.netns for h in self.hosts if h.netns in names]

    def build(self) -> None:
        """Build the network; NetnsUnavailableError (and nothing left behind) if the machine
        refuses a step."""
        reason = unavailable_reason()
        if reason is not None:
            raise NetnsUnavailableError(reason)
        self.teardown()              # a killed run's leftovers: the domain is ours now
        try:
            a, b = self.hosts
            for host in self.hosts:
                self._ip('netns', 'add', host.netns)
            self._ip('-n', a.netns, 'link', 'add', a.ifname, 'type', 'veth',
                     'peer', 'name', b.ifname, 'netns', b.netns)
            for host in self.hosts:
                self._ip('-n', host.netns, 'addr', 'add', f'{host.address}/24',
                         'dev', host.ifname)
                self._ip('-n', host.netns, 'link', 'set', 'lo', 'up')
                self._ip('-n', host.netns, 'link', 'set', host.ifname, 'up')
            self.wait_running()
        except BaseException:
            self.teardown()
            raise

    def teardown(self) -> None:
        """Delete both namespaces (the veth pair goes with them); safe to call twice.
        Processes still inside keep their namespace alive: stop them first."""
        for name in self.existing():
            self._ip('netns', 'delete', name, check=False)
        left = self.existing()
        if left:
            raise RuntimeError(f'network namespaces {left} could not be deleted')

    def __enter__(self) -> TwoHostNetwork:
        self.build()
        return self

    def __exit__(self, *exc: object) -> None:
        self.teardown()

    # -- using it --------------------------------------------------------------------------
    def env(self, **extra: str) -> dict[str, str]:
        """The test environment for a ROS process in either namespace: the run's domain, UDP
        only, multicast discovery on the subnet (no static peers: it crosses the veth)."""
        env = ros_env()
        env.pop('ROS_STATIC_PEERS', None)
        env.update(FASTDDS_BUILTIN_TRANSPORTS='UDPv4', ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
        env.update(extra)
        return env

    def run(self, host: Host, command: list[str], *, timeout: float = 60.0,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        """Run `command` in `host`'s namespace to completion (output captured)."""
        return subprocess.run(host.argv(command), capture_output=True, text=True,
                              timeout=timeout, env=env if env is not None else self.env(),
                              check=False)

    def link(self, up: bool) -> None:
        """Take the link down (both ends: no carrier either side) or bring it up again (and
        wait until it runs)."""
        for host in self.hosts:
            self._ip('-n', host.netns, 'link', 'set', host.ifname, 'up' if up else 'down')
        if up:
            self.wait_running()

    def operstate(self, host: Host) -> str:
        """The kernel's operational state of `host`'s veth end: 'up', 'down', 'lowerlayerdown'."""
        result = subprocess.run(host.argv(['cat', f'/sys/class/net/{host.ifname}/operstate']),
                                capture_output=True, text=True, timeout=TIMEOUT, check=False)
        return result.stdout.strip() or 'unknown'

    def packets(self, host: Host) -> tuple[int, int]:
        """(received, sent) packets counted on `host`'s veth end since it was built."""
        result = subprocess.run(host.argv(['cat', f'/sys/class/net/{host.ifname}/statistics/'
                                           'rx_packets', f'/sys/class/net/{host.ifname}/'
                                           'statistics/tx_packets']),
                                capture_output=True, text=True, timeout=TIMEOUT, check=True)
        rx, tx = (int(word) for word in result.stdout.split())
        return rx, tx

    def wait_running(self, timeout: float = RUNNING_TIMEOUT) -> None:
        """Wait until both veth ends are running (operstate up). The kernel gets there about a
        second after `ip link set ... up` (its link-state work is rate-limited; until then the
        interface lacks IFF_RUNNING), and a Fast DDS participant started before leaves the
        interface out for good: seen here, it neither joined the discovery multicast group on
        the veth nor bound its address, and never discovered the other side."""
        deadline = time.monotonic() + timeout
        while not all(self.operstate(host) == 'up' for host in self.hosts):
            if time.monotonic() > deadline:
                raise NetnsUnavailableError(
                    f'the veth pair {self.a.ifname}/{self.b.ifname} was set up but not running '
                    f'within {timeout:g} s')
            time.sleep(0.02)
