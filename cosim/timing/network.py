"""Network links: frames sent FIFO at a bandwidth, then a latency, some lost.

A network (``[networks.NAME]``) carries the frames of the sensor -> controller paths and,
separately (full duplex), those of the controller -> actuator paths that name it.  In
each direction the frames are transmitted one after the other in the order they are
sent (FIFO, ties by the order of the components): a frame of ``b`` bytes occupies the
medium for the *frame time* ``b/bandwidth`` from ``max(sent, end of the previous
frame)``, then arrives after a latency drawn from the network's distribution.  A frame
may be lost (the network's loss model, over the frames in transmission order); a lost
frame still occupies the medium.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Transmission", "transmit"]


@dataclass(frozen=True)
class Transmission:
    """Per frame (in the order given): when it arrives and whether it is lost."""

    arrival: np.ndarray   #: float64: transmission end + latency
    lost: np.ndarray      #: bool


def transmit(sent: Sequence[np.ndarray], frame_bytes: Sequence[float], bandwidth: float,
             latency: np.ndarray, lost: np.ndarray) -> list[Transmission]:
    """The arrival of the frames of several senders sharing one direction of a link.

    Parameters
    ----------
    sent : sequence of numpy.ndarray
        Per sender, the times its frames are sent (nondecreasing).
    frame_bytes : sequence of float
        Per sender, the size of its frames in bytes.
    bandwidth : float
        Bytes per second (``inf``: no transmission time, no queueing).
    latency : numpy.ndarray
        One latency per frame, in transmission order (``sum(len(s) for s in sent)``).
    lost : numpy.ndarray
        One loss flag per frame, in transmission order.

    Returns
    -------
    list of Transmission
        Per sender, in the order of its frames.

    Examples
    --------
    >>> out = transmit([np.array([0.0, 1.0]), np.array([0.0])], [100, 100], 100.0,
    ...                np.zeros(3), np.zeros(3, dtype=bool))
    >>> out[0].arrival.tolist(), out[1].arrival.tolist()
    ([1.0, 3.0], [2.0])
    """
    owner = np.concatenate([np.full(len(s), i) for i, s in enumerate(sent)])
    index = np.concatenate([np.arange(len(s)) for s in sent])
    t_sent = np.concatenate([np.asarray(s, dtype=float) for s in sent])
    size = np.concatenate([np.full(len(s), float(b)) for s, b in
                           zip(sent, frame_bytes, strict=True)])
    order = np.lexsort((index, owner, t_sent))
    frame = size[order] / bandwidth
    # FIFO, each frame from max(sent, end of the previous one): with S the running sum of
    # the frame times, end_m = S_m + max over j <= m of (sent_j - S_{j-1})
    total = np.cumsum(frame)
    end = total + np.maximum.accumulate(t_sent[order] - (total - frame))
    arrival = np.empty(len(order))
    gone = np.empty(len(order), dtype=bool)
    arrival[order] = end + latency
    gone[order] = lost
    # (concatenated sender by sender, frame by frame: each sender's slice in its order)
    return [Transmission(arrival[owner == i], gone[owner == i]) for i in range(len(sent))]
