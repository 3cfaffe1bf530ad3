"""The compiled kernel of :class:`cosim.ssp.transform.LinearTransformation` (imports
numba: imported by :meth:`~cosim.ssp.transform.LinearTransformation.compiled_kernel`
only).

``data = [factor, offset, u]``: :data:`cosim.components.kernel.OUTPUTS` writes ``factor * u +
offset`` for the inputs given (the Python ``evaluate``'s operations, so the compiled
and the Python loops agree bit for bit), :data:`cosim.components.kernel.ADVANCE` keeps ``u`` (the
Python ``set_inputs``; there is no other state).
"""

from __future__ import annotations

import numba

from cosim.components.kernel import ADVANCE, compile_kernel

__all__ = ["transform_kernel", "FACTOR", "OFFSET", "INPUT"]

FACTOR, OFFSET, INPUT = 0, 1, 2


def _transform_kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h,
                      action):  # pragma: no cover - compiled
    d = numba.carray(data, n_data)
    u = numba.carray(inputs, n_inputs)
    y = numba.carray(outputs, n_outputs)
    if action == ADVANCE:
        d[INPUT] = u[0]
    else:
        y[0] = d[FACTOR] * u[0] + d[OFFSET]
    return 0


transform_kernel = compile_kernel(_transform_kernel)
