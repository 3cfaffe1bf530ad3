"""The wire of process isolation: shared memory, and pipes that only wake up.

Both sides of :mod:`cosim.fmi.isolation` share one anonymous ``MAP_SHARED`` block
(:class:`SharedBlock`, made before the fork): a few control words, the time and step
size of a step, the input and output vectors, and an area for the rare pickled
messages (setup, states, terminate, an error).  A call is: the parent writes the
request code (:data:`EVALUATE`, :data:`STEP`, :data:`STEP_AND_OUTPUTS`, :data:`MESSAGE`)
and then a new request number; the child answers with the reply code (:data:`OK`,
:data:`REPLY`, :data:`ERROR`) and the request's number.  Each side waits for the other
as its spin policy says (:mod:`cosim.fmi.isolation_spin`; adaptive by default): it watches
the number for the policy's window, then announces that it sleeps (``CHILD_SLEEPS`` /
``PARENT_SLEEPS``) and blocks in ``poll`` on its wake-up pipe; the other side writes one
byte into that pipe only when the sleeper announced itself (with ``spin=0``, always).
A side that will not spin at all announces itself *before* it posts its own message
(the request, the reply), so the other side, which reads that message first, cannot
miss it.  Nothing is pickled on the hot path (evaluate, step), and while both sides
spin and keep up no system call is made.  The pipes carry no data: a byte that is not
a wake-up (an FMU writing into a descriptor it does not own) is only an early wake-up.
The words are plain loads and stores, without a memory fence: a side that spun and
then blocks announces itself while the other may be posting its message, and the two
can cross (each reads the other's word before its own store is seen).  Such a missed
wake-up costs one poll period (:data:`FIRST_SLEEP`, doubling to :data:`LONGEST_SLEEP`),
never a hang.
"""

from __future__ import annotations

import mmap
import os

import numpy as np

__all__ = ["EVALUATE", "STEP", "STEP_AND_OUTPUTS", "MESSAGE", "OK", "REPLY", "ERROR",
           "DEFAULT_SPIN", "FIRST_SLEEP", "LONGEST_SLEEP", "MESSAGE_BYTES", "SharedBlock",
           "wake"]

# request codes (written by the parent)
EVALUATE = 1          #: set the inputs, evaluate: the outputs in the shared block
STEP = 2              #: set the inputs, step (time and step size in the shared block)
STEP_AND_OUTPUTS = 3  #: the same, then the outputs after the step
MESSAGE = 4           #: a pickled ``(call, *args)`` in the message area
# reply codes (written by the child)
OK = 1                #: done; the results (if any) are in the shared block
REPLY = 2             #: done; a pickled return value in the message area
ERROR = 3             #: failed; the encoded exception (pickled) in the message area

#: The spin setting of ``ProcessIsolated`` by default: each side spins on the shared
#: block only while that pays (:class:`cosim.fmi.isolation_spin.AdaptiveSpin`).
DEFAULT_SPIN = "adaptive"
#: First and longest poll period (s) of a side that sleeps (a missed wake-up costs one).
FIRST_SLEEP, LONGEST_SLEEP = 1e-3, 0.05
#: Size of the message area (bytes): call names, handles, messages.
MESSAGE_BYTES = 1 << 20

# control words
REQUEST, REPLIED, CHILD_SLEEPS, PARENT_SLEEPS, OPERATION, KIND, LENGTH = range(7)
_CONTROL_BYTES = 64


class SharedBlock:
    """The memory the parent and the child share.

    Parameters
    ----------
    n_inputs, n_outputs : int
        Lengths of the input and output vectors.

    Attributes
    ----------
    control : memoryview
        int64 words: the request number and the number replied to, who sleeps, the
        request and reply codes, the length of the message.
    header : numpy.ndarray
        ``[time, step_size]`` of the next step.
    inputs, outputs : numpy.ndarray
        The input and output vectors (float64).
    """

    def __init__(self, n_inputs: int, n_outputs: int) -> None:
        vectors = 8 * (2 + n_inputs + n_outputs)
        self._message_at = _CONTROL_BYTES + -(-vectors // 64) * 64
        self._memory = mmap.mmap(-1, self._message_at + MESSAGE_BYTES)
        self.control = memoryview(self._memory)[:_CONTROL_BYTES].cast("q")
        block = np.frombuffer(self._memory, dtype=np.float64, count=vectors // 8,
                              offset=_CONTROL_BYTES)
        self.header = block[:2]
        self.inputs = block[2:2 + n_inputs]
        self.outputs = block[2 + n_inputs:]

    def put_message(self, payload: bytes) -> None:
        """Store a pickled message (its length in ``LENGTH``).

        Parameters
        ----------
        payload : bytes
            At most :data:`MESSAGE_BYTES`.
        """
        if len(payload) > MESSAGE_BYTES:
            raise ValueError(f"a message of {len(payload)} bytes (at most {MESSAGE_BYTES})")
        self._memory[self._message_at:self._message_at + len(payload)] = payload
        self.control[LENGTH] = len(payload)

    def get_message(self) -> bytes:
        """The message stored last."""
        n = self.control[LENGTH]
        if not 0 <= n <= MESSAGE_BYTES:
            raise ValueError(f"a message of {n} bytes")
        return self._memory[self._message_at:self._message_at + n]


def wake(fd: int) -> None:
    """One byte into a sleeper's (non-blocking) wake-up pipe; a full pipe wakes it too.

    Parameters
    ----------
    fd : int
        The write end of the pipe.
    """
    try:
        os.write(fd, b"w")
    except (BlockingIOError, BrokenPipeError):
        pass
