"""CasADi Functions evaluated on NumPy arrays through CasADi's buffer interface.

Calling a Function with NumPy arguments converts each argument to a DM and each result
back: 16 ms each way for the 12 x 21 605 states and sensitivities of fig07's 12 h with
four directions, whose integration takes 0.3 s. The buffer interface reads and writes
the arrays' memory instead (a dense CasADi matrix is stored by columns, as a
Fortran-ordered array is).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np


class BufferedFunction:
    """A Function evaluated numerically on NumPy arrays: the named dense ``inputs`` in,
    the named dense ``outputs`` out (the other inputs are zero, the other outputs not
    computed).

    One evaluation at a time (the buffer is its memory): each worker thread has its own,
    as it has its own integrators. ``stats()`` are the last evaluation's statistics (for
    an integrator, SUNDIALS' step counts).
    """

    def __init__(self, function: ca.Function, inputs: Sequence[str], outputs: Sequence[str]):
        self.inputs = tuple(inputs)
        for names, index, nnz, numel in ((inputs, function.index_in, function.nnz_in,
                                          function.numel_in),
                                         (outputs, function.index_out, function.nnz_out,
                                          function.numel_out)):
            sparse = [name for name in names if nnz(index(name)) != numel(index(name))]
            if sparse:
                raise ValueError(f"{function.name()}: {', '.join(sparse)} not dense")
        self._buffer, self._evaluate = function.buffer()
        self._in = [(function.index_in(name), function.size_in(function.index_in(name)))
                    for name in inputs]
        self._out = [(function.index_out(name), function.size_out(function.index_out(name)))
                     for name in outputs]
        self._arrays: list[np.ndarray] = []  # the inputs, alive while the buffer points there
        self._stats: dict = {}

    def __call__(self, values: Mapping[str, np.ndarray | float]) -> list[np.ndarray]:
        """The outputs (arrays of their shapes) for ``values`` of the inputs (arrays or
        numbers of their shapes)."""
        buffer = self._buffer
        self._arrays = [np.asfortranarray(values[name], dtype=float).reshape(shape, order="F")
                        for name, (_, shape) in zip(self.inputs, self._in)]
        for (index, _), array in zip(self._in, self._arrays):
            buffer.set_arg(index, memoryview(array.ravel(order="F")))
        results = [np.empty(shape, order="F") for _, shape in self._out]
        for (index, _), array in zip(self._out, results):
            buffer.set_res(index, memoryview(array.ravel(order="F")))
        try:
            self._evaluate()
        finally:
            self._stats = _stats(buffer)
        return results

    def stats(self) -> dict:
        """Statistics of the last evaluation."""
        return dict(self._stats)


def _stats(buffer) -> dict:
    """The buffer's statistics; none for the Functions that keep none (an External)."""
    try:
        return buffer.stats()
    except RuntimeError:
        return {}
