"""numba's compile, with a disk cache keyed on the whole kernel package.

numba keeps each compiled function in a cache whose index carries a stamp of the
function's own source file; a function compiled into a caller in another file is not in
that stamp, so after an edit of the callee the caller's cache would hand back the older
compile. Here the stamp is a hash of every source file of this package
and of the modules outside it whose constants it compiles in (:data:`OUTSIDE_SOURCES`)
(:func:`package_stamp`), so any edit to the kernel or to one of those constants recompiles
all of it, and the files can follow the maths (one concern each) instead of sharing one
stamp.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, TypeVar, cast

import numba
from numba.core import types
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)
from numba.core.dispatcher import Dispatcher
from numba.core.registry import CPUDispatcher

F = TypeVar("F", bound=Callable[..., Any])

PACKAGE_DIR = Path(__file__).resolve().parent
"""The kernel package's directory (every ``*.py`` in it goes into the stamp)."""

OUTSIDE_SOURCES = (
    PACKAGE_DIR.parent / "formulation.py",
    PACKAGE_DIR.parent / "spline.py",
    PACKAGE_DIR.parent / "tolerances.py",
    PACKAGE_DIR.parent.parent / "timegrid.py",
)
"""The modules outside the package that the kernel imports from: numba compiles their
constants in (a tolerance, the spline's time scale), so they go into the stamp too (tested
to be every such module; one missing, as in a copy of this file alone, is left out)."""


@lru_cache(maxsize=8)
def _stamp_of(signature: tuple[tuple[str, int, int], ...]) -> str:
    """SHA-256 of the files named in ``signature`` ((path, mtime [ns], size) each)."""
    digest = hashlib.sha256()
    for path, _, _ in signature:
        digest.update(Path(path).name.encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def package_stamp() -> str:
    """A hash of every source file of the kernel package and of :data:`OUTSIDE_SOURCES`
    (re-read when a file's time or size changes)."""
    files = [*sorted(PACKAGE_DIR.glob("*.py")), *(p for p in OUTSIDE_SOURCES if p.exists())]
    signature = tuple((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in files)
    return _stamp_of(signature)


class _PackageStamp:
    """Locator mixin: the freshness stamp is the package's, not one file's."""

    def get_source_stamp(self) -> str:
        return package_stamp()


class _UserProvidedLocator(_PackageStamp, UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR``, when set."""


class _InTreeLocator(_PackageStamp, InTreeCacheLocator):
    """``__pycache__`` beside the sources, when writable."""


class _UserWideLocator(_PackageStamp, UserWideCacheLocator):
    """The user's cache directory (a read-only install)."""


class _KernelCacheImpl(CompileResultCacheImpl):
    _locator_classes = [  # noqa: RUF012 (numba's own class attribute)
        _UserProvidedLocator,
        _InTreeLocator,
        _UserWideLocator,
    ]


class KernelCache(FunctionCache):
    """numba's function cache with the package-wide stamp."""

    _impl_class = _KernelCacheImpl


class KernelDispatcher(CPUDispatcher):
    """numba's dispatcher, compiling a call from compiled code for its arguments' types,
    not their values: numba otherwise types a constant argument (``0``, ``False``) as a
    literal and compiles the callee once more for each distinct constant it is called
    with (a bool flag's two values and the variable each a compile of their own). Measure
    with ``ocp-hand compile`` from an empty ``NUMBA_CACHE_DIR``."""

    def get_call_template(self, args: Any, kws: Any) -> Any:
        return super().get_call_template(
            tuple(types.unliteral(a) for a in args),
            {k: types.unliteral(v) for k, v in kws.items()},
        )


def _jit(fn: F) -> F:
    """Compiled by numba (cached on disk under the package stamp), releasing the
    interpreter lock while it runs, with numpy's error model (a float division by zero
    gives inf or NaN, which the solvers' finiteness checks take, instead of raising);
    ``fn.py_func`` is the plain Python (the tests run both). With ``NUMBA_DISABLE_JIT``
    set, ``fn`` itself.

    A compiled function counts a reference on entry, and drops it on return, for each
    array it takes (each of a named tuple's) that it uses past a call it makes to a
    compiled function not inlined, or past an array it makes, and for the arrays of a
    named tuple it passes to a function it inlines; once a call of it, however many calls
    it makes (numba checks each call's status, and its pruning of the counts gives up
    there). A function that calls nothing and makes no array counts nothing: the kernel's
    most called functions are such leaves (counted with a debugger's breakpoints on
    ``NRT_incref`` and ``NRT_decref``, ``docs/optimisation.md``)."""
    return _compiled(fn, "never")


def _jit_inline(fn: F) -> F:
    """:func:`_jit`, and inlined into its compiled callers (numba's ``inline="always"``):
    for a small function called many times a solve with the finger's many arrays, whose
    call otherwise costs more than its arithmetic (passing the arrays' references: about
    0.15 us a call level on the 3D fingertip)."""
    return _compiled(fn, "always")


def _compiled(fn: F, inline: Literal["never", "always"]) -> F:
    """``fn`` compiled as :func:`_jit` says, numba's ``inline`` option given."""
    compiled: Any = numba.njit(nogil=True, inline=inline, error_model="numpy")(fn)
    if isinstance(compiled, Dispatcher):
        if type(compiled) is CPUDispatcher:  # the class numba made, with one method more
            compiled.__class__ = KernelDispatcher
        compiled._cache = KernelCache(compiled.py_func)  # type: ignore[attr-defined]
    return cast(F, compiled)


__all__ = ["OUTSIDE_SOURCES", "KernelCache", "KernelDispatcher", "package_stamp"]
