"""The wire of process isolation: shared vectors and one-byte requests and replies.

Both sides of :mod:`cosim.isolation` share one anonymous ``MAP_SHARED`` memory block
(:class:`SharedVectors`: the time and step size of a step, the inputs, the outputs) and
talk through two pipes.  A request is one byte (:data:`EVALUATE`, :data:`STEP`,
:data:`STEP_AND_OUTPUTS`, or :data:`MESSAGE` followed by a pickled frame for the rare
calls: setup, states, terminate); a reply is one byte (:data:`OK`: the results are in
the shared block, :data:`REPLY` or :data:`ERROR` followed by a pickled frame).  Nothing
is pickled on the hot path (evaluate, step): one byte each way and the vectors in place.

A frame is a 4-byte little-endian length and that many bytes; a length beyond
:data:`MAX_FRAME` is garbage (the child's process wrote into its channel).
"""

from __future__ import annotations

import mmap
import os
import struct

import numpy as np

__all__ = ["EVALUATE", "STEP", "STEP_AND_OUTPUTS", "MESSAGE", "OK", "REPLY", "ERROR",
           "REPLIES", "MAX_FRAME", "SharedVectors", "frame", "write_all"]

EVALUATE = b"e"          #: set the inputs, evaluate: the outputs in the shared block
STEP = b"s"              #: set the inputs, step (time and step size in the shared block)
STEP_AND_OUTPUTS = b"S"  #: the same, then the outputs after the step
MESSAGE = b"m"           #: a pickled ``(call, *args)`` frame follows
OK = b"k"                #: done; the results (if any) are in the shared block
REPLY = b"r"             #: done; a pickled return value frame follows
ERROR = b"x"             #: failed; a frame with the encoded exception follows
REPLIES = (OK, REPLY, ERROR)

#: Largest frame accepted (bytes): the frames carry call names, handles and messages.
MAX_FRAME = 64 << 20

_LENGTH = struct.Struct("<I")


class SharedVectors:
    """The block of memory the parent and the child share (created before the fork).

    Parameters
    ----------
    n_inputs, n_outputs : int
        Lengths of the input and output vectors.

    Attributes
    ----------
    header : numpy.ndarray
        ``[time, step_size]`` of the next step.
    inputs, outputs : numpy.ndarray
        Views of the input and output vectors (float64).
    """

    def __init__(self, n_inputs: int, n_outputs: int) -> None:
        self._memory = mmap.mmap(-1, max(mmap.PAGESIZE, 8 * (2 + n_inputs + n_outputs)))
        block = np.frombuffer(self._memory, dtype=np.float64)
        self.header = block[:2]
        self.inputs = block[2:2 + n_inputs]
        self.outputs = block[2 + n_inputs:2 + n_inputs + n_outputs]


def frame(payload: bytes) -> bytes:
    """``payload`` with its length in front."""
    return _LENGTH.pack(len(payload)) + payload


def frame_length(header: bytes) -> int:
    """The payload length announced by a frame's 4-byte header."""
    return _LENGTH.unpack(header)[0]


def write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` (a pipe may take a large write in pieces)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
