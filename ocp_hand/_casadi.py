"""Fast repeated evaluation of small CasADi Functions from numpy.

A plain ``Function.__call__`` from Python costs about 25 us in argument
conversion; the buffer interface (``Function.buffer``) evaluates in place on
preallocated numpy arrays for well under 1 us, which matters for the
hand-written iterative methods that evaluate the objective many thousand times.
"""

from __future__ import annotations

import threading
from typing import Any

import casadi as ca
import numpy as np

IPOPT_LOCK = threading.Lock()
"""Held around every IPOPT solve of the process (the trajectory optimisation's and the IK's):
IPOPT's linear solver MUMPS is not thread-safe, and two solves at once on threads (the
``threads`` option, a live loop's fallback) can crash the process (Ipopt issue 733, CasADi
issue 3456; seen here as a segmentation fault of ``ocp-hand bench ocp_3d`` with IPOPT on
the fingers' two threads). The fast solver's fingers stay parallel; IPOPT's take turns."""

Symbolic = Any
"""A CasADi symbolic expression (``SX`` or ``MX``).

casadi's bundled SWIG annotations do not type symbolic arithmetic (an ``SX | MX``
union has no ``+``; ``vertcat`` is declared to take ``Sparsity``), so expressions
are typed through this one alias; Functions, DMs and numeric code keep casadi's own
types."""


class BufferedFunction:
    """A CasADi Function evaluated through its buffer interface.

    Parameters
    ----------
    fn : casadi.Function
        Function with dense inputs and outputs.

    Notes
    -----
    Inputs are copied into the preallocated buffers; outputs are returned as
    copies, so callers may keep them.
    """

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._args = [np.zeros(fn.numel_in(i)) for i in range(fn.n_in())]
        self._res = [np.zeros(fn.numel_out(i)) for i in range(fn.n_out())]
        self._shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        self._buf, self._trigger = fn.buffer()
        # casadi's stubs declare a third ``size`` argument the binding does not take
        for i, a in enumerate(self._args):
            self._buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        for i, r in enumerate(self._res):
            self._buf.set_res(i, memoryview(r))  # type: ignore[call-arg, arg-type]

    def __call__(self, *args: np.ndarray | float) -> list[np.ndarray]:
        for buf, a in zip(self._args, args, strict=True):
            buf[:] = np.ravel(a)
        self._trigger()
        out = []
        for r, (n1, n2) in zip(self._res, self._shapes, strict=True):
            # CasADi stores column-major
            out.append(r.reshape(n2, n1).T.copy() if n2 > 1 else r.copy())
        return out
