"""rclpy's internals that the spin and the Taker use, in one place, and whether they are there.

The spin (spin.py, `Turns`) and the Taker wait on one reused rcl wait set and take messages,
requests and timer calls themselves, so that a service is served before a flooded topic and
a lock-step round trip pays for one wait: rclpy's executors cannot do either (spin.py's
docstring). That needs rclpy's private layer, as Jazzy's rclpy has it: the pybind11 WaitSet,
the entities' `handle` methods (take_message, service_take_request, is_timer_ready,
call_timer), Node's lists of its entities and a subscription's callback type. Nothing else
in the project touches them.

`INTERNALS` says whether they are there and not turned off: set BLDC_SPIN=executor in the
environment to turn them off. Without them every node spins on rclpy's public
SingleThreadedExecutor (spin.py, `spin_with_executor`): the same callbacks and the same
results, but served in the executor's order, so a flood on a command topic can delay a
service. The recorder, the replay node and the live view need the internals (their Taker
takes raw messages with their message info) and say so in one line without them.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from functools import partial
from typing import Any

try:
    from rclpy._rclpy_pybind11 import RCLError, WaitSet
except ImportError:                      # another rclpy: the public executor only
    WaitSet = None

    class RCLError(RuntimeError):        # type: ignore[no-redef]
        """Stands in for rclpy's: never raised."""

_NEEDED = ('clear_entities', 'add_subscription', 'add_service', 'add_timer', 'wait',
           'get_ready_entities')
INTERNALS = (WaitSet is not None and all(hasattr(WaitSet, name) for name in _NEEDED)
             and os.environ.get('BLDC_SPIN', '') != 'executor')

__all__ = ['INTERNALS', 'RCLError', 'entities', 'internals_missing', 'new_wait_set',
           'require_internals',
           'message_taker', 'ready_subscriptions', 'take_request', 'takes_message_info',
           'timer_ready_then_call', 'wait']


def internals_missing(what: str) -> str | None:
    """Why `what`, which takes messages from a wait set itself, cannot run here; None if it
    can."""
    if INTERNALS:
        return None
    why = ('BLDC_SPIN=executor is set' if os.environ.get('BLDC_SPIN', '') == 'executor'
           else "this rclpy has no rclpy._rclpy_pybind11.WaitSet as Jazzy's has")
    return f'{what} takes messages from an rcl wait set itself, and {why}'


def require_internals(what: str) -> None:
    """RuntimeError naming `what` if the internals are not there."""
    missing = internals_missing(what)
    if missing is not None:
        raise RuntimeError(missing)


def new_wait_set(context: Any, subscriptions: int, timers: int = 0, services: int = 0) -> Any:
    """A wait set for that many subscriptions, timers and services of `context`."""
    return WaitSet(subscriptions, 0, timers, 0, services, 0, context.handle)


def wait(wait_set: Any, timeout: float, subscriptions: Iterable[Any] = (),
         services: Iterable[Any] = (), timers: Iterable[Any] = ()) -> None:
    """Wait up to `timeout` s until one of these entities is ready."""
    wait_set.clear_entities()
    for sub in subscriptions:
        wait_set.add_subscription(sub.handle)
    for srv in services:
        wait_set.add_service(srv.handle)
    for timer in timers:
        wait_set.add_timer(timer.handle)
    wait_set.wait(int(max(timeout, 0.0) * 1e9))


def ready_subscriptions(wait_set: Any, subscriptions: Iterable[Any]) -> list[bool]:
    """Whether each of `subscriptions` is ready after a wait."""
    ready = wait_set.get_ready_entities('subscription')
    return [sub.handle.pointer in ready for sub in subscriptions]


def message_taker(subscription: Any) -> Callable[[], Any]:
    """`take()`: the subscription's next message as (message, info), or None if there is
    none."""
    return partial(subscription.handle.take_message, subscription.msg_type, subscription.raw)


def take_request(service: Any) -> tuple[Any, Any]:
    """The service's next request and its header (header None: there is none)."""
    return service.handle.service_take_request(service.srv_type.Request)


def timer_ready_then_call(timer: Any) -> bool:
    """Whether the timer is due; if it is, it is marked called (its callback is the caller's
    to run)."""
    handle = timer.handle
    if not handle.is_timer_ready():
        return False
    handle.call_timer()
    return True


def entities(node: Any) -> tuple[list[Any], list[Any], list[Any]]:
    """The node's subscriptions, services and timers."""
    return node._subscriptions, node._services, node._timers


def takes_message_info(subscription: Any) -> bool:
    """Whether its callback takes (message, info)."""
    return subscription._callback_type is type(subscription).CallbackType.WithMessageInfo
