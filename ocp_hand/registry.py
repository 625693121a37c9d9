"""One registry type for everything chosen by name.

Interpolants, IK methods, trajectory methods, bench blocks, CLI commands, and
later glove sources, rig back-ends, log formats and writers are all
:class:`Registry` objects. An entry carries a name, a one-line description, a
tag and a *target*: either the object itself or a ``"module:attribute"`` string
that is imported the first time the entry is used, so that listing a registry
(``ocp-hand methods``) imports no solver, plotting or scipy module.

An unknown name raises :class:`~ocp_hand.errors.UnknownNameError` that suggests
the closest registered names instead of listing them all.
"""

from __future__ import annotations

import contextvars
import importlib
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from .errors import UnknownNameError, unknown_name

T = TypeVar("T")

RECOMMENDED = "recommended"
"""What to use when in doubt."""
PAPER = "paper"
"""Reproduces the seed paper."""
BASELINE = "baseline"
"""A library or textbook method, for comparison."""
EXPERIMENTAL = "experimental"
"""Works, but measured worse, or for studies only."""

TAGS: tuple[str, ...] = (RECOMMENDED, PAPER, BASELINE, EXPERIMENTAL)
"""The tags an entry may carry, in the order listings show them."""


@dataclass
class Entry(Generic[T]):
    """A named registry entry.

    Attributes
    ----------
    name : str
        Registry name.
    description : str
        One line for listings.
    tag : str
        One of :data:`TAGS`.
    target : object or str
        The entry's object, or ``"module:attribute"`` to import on first use.
    family : str
        A grouping within the registry (e.g. ``ocp`` among the methods).
    meta : dict
        Whatever else the registry's owner records (e.g. which options a method takes).
    """

    name: str
    description: str
    tag: str
    target: T | str
    family: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    _loaded: Any = field(default=None, repr=False)

    def load(self) -> T:
        """The entry's object, imported on first use (the import's time counted by an active
        :func:`measure_loads`)."""
        if self._loaded is None:
            if isinstance(self.target, str) and ":" in self.target:
                module, _, attr = self.target.partition(":")
                with _LoadTimer():
                    obj: Any = importlib.import_module(module)
                for part in attr.split("."):
                    obj = getattr(obj, part)
                self._loaded = obj
            else:
                self._loaded = self.target
        return self._loaded


@dataclass
class LoadTime:
    """Time spent importing registry entries' code while it was active [s]."""

    seconds: float = 0.0


_LOADS: contextvars.ContextVar[LoadTime | None] = contextvars.ContextVar("loads", default=None)
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("load_depth", default=0)


class _LoadTimer:
    """Times one entry's import into the active :class:`LoadTime` (outermost imports only:
    an entry loaded while another's module imports is inside that one's time)."""

    def __enter__(self) -> None:
        self._depth = _DEPTH.set(_DEPTH.get() + 1)
        self._t0 = time.perf_counter()

    def __exit__(self, *exc: object) -> None:
        spent = time.perf_counter() - self._t0
        _DEPTH.reset(self._depth)
        clock = _LOADS.get()
        if clock is not None and _DEPTH.get() == 0:
            clock.seconds += spent


@contextmanager
def measure_loads() -> Iterator[LoadTime]:
    """Count the time registry entries spend importing their code (a method's solver, an
    interpolant's scipy) inside the ``with`` block: start-up, which a solve's timings
    report apart."""
    clock = LoadTime()
    token = _LOADS.set(clock)
    try:
        yield clock
    finally:
        _LOADS.reset(token)


class Registry(Generic[T]):
    """Named entries, loaded lazily.

    Parameters
    ----------
    kind : str
        What the entries are, for messages (``"method"``, ``"interpolation"``).
    hint : str, optional
        Where to see the names, for messages (``"see `ocp-hand methods`"``).
    """

    def __init__(self, kind: str, hint: str = ""):
        self.kind = kind
        self.hint = hint
        self._entries: dict[str, Entry[T]] = {}
        self._providers: list[Callable[[Registry[T]], None]] = []

    # ------------------------------------------------------------------ filling
    def add(
        self,
        name: str,
        description: str,
        tag: str,
        target: T | str,
        *,
        family: str = "",
        **meta: Any,
    ) -> Entry[T]:
        """Register an entry; a repeated name or an unknown tag is a programming error."""
        if tag not in TAGS:
            raise ValueError(f"{self.kind} {name!r}: tag {tag!r} is not one of {TAGS}")
        if name in self._entries:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        entry: Entry[T] = Entry(name, description, tag, target, family, dict(meta))
        self._entries[name] = entry
        return entry

    def add_provider(self, provider: Callable[[Registry[T]], None]) -> None:
        """Register a callable that adds entries the first time the registry is read.

        For entries derived from other registries (every interpolation x IK
        method), so that they are not all spelled out at import.
        """
        self._providers.append(provider)

    def _fill(self) -> None:
        while self._providers:
            self._providers.pop(0)(self)

    # ------------------------------------------------------------------ reading
    def __contains__(self, name: object) -> bool:
        self._fill()
        return name in self._entries

    def __iter__(self) -> Iterator[Entry[T]]:
        self._fill()
        return iter(list(self._entries.values()))

    def __len__(self) -> int:
        self._fill()
        return len(self._entries)

    def names(self, *, tag: str | None = None, family: str | None = None) -> tuple[str, ...]:
        """Registered names in registration order, optionally only one tag or family."""
        return tuple(
            e.name
            for e in self
            if (tag is None or e.tag == tag) and (family is None or e.family == family)
        )

    def families(self) -> tuple[str, ...]:
        """The families present, in order of first appearance."""
        return tuple(dict.fromkeys(e.family for e in self))

    def entry(self, name: str) -> Entry[T]:
        """The entry registered as ``name``; an unknown name suggests the closest ones."""
        self._fill()
        try:
            return self._entries[name]
        except KeyError:
            raise self.unknown(name) from None

    def get(self, name: str) -> T:
        """The object registered as ``name`` (imported on first use)."""
        return self.entry(name).load()

    def unknown(self, name: str) -> UnknownNameError:
        """The error for an unknown ``name``: the closest names, or all of a short list."""
        return unknown_name(self.kind, name, tuple(self._entries), self.hint)
