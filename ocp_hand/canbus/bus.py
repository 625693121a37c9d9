"""CAN buses: opening one, and receiving from one that may fail.

* :func:`open_bus` opens any python-can interface (socketcan, pcan, kvaser, vector,
  virtual, udp_multicast, ...). Arguments not given are left to python-can, so its
  configuration file (``~/can.conf``, ``can.ini``) and ``CAN_INTERFACE``,
  ``CAN_CHANNEL``, ``CAN_BITRATE`` environment variables fill them.
* :func:`replay` paces a log's frames as recorded (``can.MessageSync``) or passes them
  on as fast as they are read (logs: :mod:`ocp_hand.canbus.logs`).
* :class:`LiveSource` receives through ``can.Notifier`` into listeners; a bus that
  errors or disappears is shut down and reopened with exponential backoff, and each
  gap is recorded.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import can

from ..errors import InputError, unknown_name


@dataclass(frozen=True)
class BusConfig:
    """How to open a bus; None leaves a setting to python-can's configuration."""

    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None
    fd: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        """``interface/channel`` for messages."""
        return f"{self.interface or '<config>'}/{self.channel or '<config>'}"


def parse_bus_options(items: list[str] | None, flag: str = "--bus-option") -> dict[str, Any]:
    """``["port=43114", "fd=false"]`` as keyword arguments of ``can.Bus`` (whole numbers as
    int, true/false as bool, the rest as text)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"{flag} {item!r}: expected KEY=VALUE")
        v: Any = value.strip()
        if v.lower() in ("true", "false"):
            v = v.lower() == "true"
        else:
            try:
                v = int(v, 0)
            except ValueError:
                pass
        out[key.strip()] = v
    return out


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the bus ``config`` names.

    Raises
    ------
    InputError
        An unknown interface name, or a channel that cannot be opened (one line).
    """
    kwargs: dict[str, Any] = dict(config.extra)
    for key in ("interface", "channel", "bitrate"):
        v = getattr(config, key)
        if v is not None:
            kwargs[key] = v
    if config.fd:
        kwargs["fd"] = True
    if config.interface is not None and config.interface not in can.interfaces.VALID_INTERFACES:
        raise unknown_name(
            "CAN interface",
            config.interface,
            sorted(can.interfaces.VALID_INTERFACES),
            "python-can's interfaces: python -c 'import can; print(can.VALID_INTERFACES)'",
        )
    try:
        return can.Bus(**kwargs)
    except can.CanInterfaceNotImplementedError as exc:
        raise InputError(f"CAN interface {config.describe()}: {exc}") from None
    except (can.CanError, OSError, ValueError, TypeError, ImportError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot open CAN bus {config.describe()}: {first}") from None


def replay(messages: Iterable[can.Message], realtime: bool) -> Iterable[can.Message]:
    """``messages`` at their recorded pace (``can.MessageSync``) or as they come."""
    return can.MessageSync(messages, timestamps=True) if realtime else messages


class _ErrorHook(can.Listener):
    """Tells the :class:`LiveSource` when the notifier's receive thread hits an error."""

    def __init__(self, source: LiveSource):
        self.source = source

    def on_message_received(self, msg: can.Message) -> None:
        """Frames are forwarded elsewhere."""

    def on_error(self, exc: Exception) -> None:
        """Mark the bus failed; :meth:`LiveSource.supervise` reopens it."""
        self.source._fail(exc)


class LiveSource:
    """A bus received through ``can.Notifier``, reopened with backoff when it fails.

    The listeners get every frame; they are not stopped when the bus is reopened or the
    source stops (``can.Notifier.stop`` would stop them): their owner stops them.

    Parameters
    ----------
    config : BusConfig
        The bus to open.
    listeners : list
        python-can listeners (or callables) that get every frame.
    opener : callable, optional
        Opens the bus (tests pass a fault-injecting one); :func:`open_bus` by default.
    backoff_s : tuple of float
        First and largest wait between reopening attempts [s]; it doubles each time.
    bus : can.BusABC, optional
        A bus already open (the first one); it is shut down by :meth:`stop`.
    """

    def __init__(
        self,
        config: BusConfig,
        listeners: list[Any],
        opener: Callable[[BusConfig], can.BusABC] = open_bus,
        backoff_s: tuple[float, float] = (0.05, 2.0),
        bus: can.BusABC | None = None,
    ):
        self.config = config
        self.opener = opener
        self.backoff_s = backoff_s
        self.gaps: list[tuple[float, float, str]] = []
        """``(from_s, to_s, why)`` wall-clock spans with no bus (reopening)."""
        self.reopens = 0
        self._failed = threading.Event()
        self._why = ""
        self.bus: can.BusABC | None = bus
        self.notifier: can.Notifier | None = None
        self._calls = [
            getattr(x, "on_message_received", x) for x in listeners
        ]  # bound methods or callables
        self._hook = _ErrorHook(self)

    def add_listener(self, listener: Any) -> None:
        """Also give every frame to ``listener`` (a python-can listener or a callable)."""
        self._calls.append(getattr(listener, "on_message_received", listener))

    def _forward(self, msg: can.Message) -> None:
        for call in self._calls:
            call(msg)

    def _fail(self, exc: Exception) -> None:
        self._why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        self._failed.set()

    def _listen(self) -> None:
        assert self.bus is not None
        self.notifier = can.Notifier(self.bus, [self._forward, self._hook], timeout=0.05)

    def start(self) -> LiveSource:
        """Open the bus and start receiving (raises :class:`InputError` if it cannot open)."""
        if self.bus is None:
            self.bus = self.opener(self.config)
        self._listen()
        return self

    def supervise(self, deadline_s: float | None = None) -> None:
        """Reopen the bus if it failed, waiting with backoff (until ``deadline_s``,
        a ``time.monotonic`` value, if given). Call it from the main loop."""
        if not self._failed.is_set():
            return
        t_fail = time.time()
        self._close()
        wait = self.backoff_s[0]
        while True:
            try:
                self.bus = self.opener(self.config)
                break
            except InputError as exc:
                self._why = f"{self._why}; reopening: {exc}"
                if deadline_s is not None and time.monotonic() + wait > deadline_s:
                    self.gaps.append((t_fail, time.time(), self._why))
                    raise
                time.sleep(wait)
                wait = min(2 * wait, self.backoff_s[1])
        self._failed.clear()
        self.reopens += 1
        self.gaps.append((t_fail, time.time(), self._why))
        self._listen()

    def listen(self, duration_s: float | None = None) -> None:
        """Start, receive (reopening the bus when it fails) until ``duration_s`` has passed
        or Ctrl-C, then stop."""
        t0 = time.monotonic()
        self.start()
        try:
            while duration_s is None or time.monotonic() - t0 < duration_s:
                time.sleep(0.02)
                self.supervise()
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    @property
    def failed(self) -> bool:
        """True while the bus has failed and not been reopened."""
        return self._failed.is_set()

    def _close(self) -> None:
        if self.notifier is not None:
            self.notifier.stop(timeout=1.0)
            self.notifier = None
        if self.bus is not None:
            try:
                self.bus.shutdown()
            except Exception:  # a bus that is gone may fail to shut down; it is gone
                pass
            self.bus = None

    def stop(self) -> None:
        """Stop receiving and shut the bus down (the listeners are left to their owner)."""
        self._close()

    def __enter__(self) -> LiveSource:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


__all__ = ["BusConfig", "LiveSource", "open_bus", "parse_bus_options", "replay"]
