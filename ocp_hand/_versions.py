"""Package versions, read from the installed metadata on first use.

``importlib.metadata`` costs a process about 35 ms to import (it brings the ``email``
package), so nothing reads it at import time: ``ocp_hand.__version__`` and the versions a
JSON output records are read when asked for.
"""

from __future__ import annotations

import platform
from functools import cache

PACKAGES = ("ocp-hand", "casadi", "numpy", "scipy", "nlopt")
"""The packages whose versions outputs record."""


@cache
def version_of(package: str) -> str:
    """The installed version of ``package``, or ``"not installed"``."""
    import importlib.metadata  # here: its import costs every command 35 ms

    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def package_versions() -> dict[str, str]:
    """Versions of Python, ocp-hand and its numerical dependencies."""
    return {"python": platform.python_version(), **{p: version_of(p) for p in PACKAGES}}


def ocp_hand_version() -> str:
    """ocp-hand's own version (``0+unknown`` when it is not installed)."""
    v = version_of("ocp-hand")
    return "0+unknown" if v == "not installed" else v


__all__ = ["PACKAGES", "ocp_hand_version", "package_versions", "version_of"]
