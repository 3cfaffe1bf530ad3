"""Benchmark: one round trip between two processes that alternate strictly, by the way
the waiting side is woken.  The question of ``bench/bench_isolation.py``'s blocking
cost: is it the pipe (``cosim.fmi.isolation_wire``), or the wake-up itself?

Run ``python bench/bench_wakeup.py [--trips 20000] [--repeat 3] [--load N]``.  Not a
test: the numbers depend on the machine and its load.

A parent and a forked child share one ``MAP_SHARED`` page; the parent posts a request
number, the child answers it, ``--trips`` times.  Each side waits for the other

- ``pipe``: in ``poll`` on a pipe the other writes one byte into (as
  ``ProcessIsolated(spin=0)`` does);
- ``futex``: in ``FUTEX_WAIT`` on the shared word itself, woken by ``FUTEX_WAKE``
  (``syscall(SYS_futex)`` through ctypes; Linux x86-64 and aarch64);
- ``spin``: by watching the shared word (no system call; burns a core while waiting).

Printed: microseconds per round trip (wall) and the parent's CPU per round trip, best
of ``--repeat``.
"""

from __future__ import annotations

import argparse
import ctypes
import mmap
import os
import platform
import select
import subprocess
import sys
import time

_SYS_FUTEX = {"x86_64": 202, "aarch64": 98}.get(platform.machine())
_FUTEX_WAIT, _FUTEX_WAKE = 0, 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _futex_calls(memory: mmap.mmap):
    """``(wait(i, old), wake(i))`` on the int64 words of ``memory`` (their low half)."""
    libc = ctypes.CDLL(None, use_errno=True)
    syscall = libc.syscall
    syscall.restype = ctypes.c_long
    syscall.argtypes = [ctypes.c_long, ctypes.c_void_p, ctypes.c_int, ctypes.c_int,
                        ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
    base = ctypes.addressof(ctypes.c_char.from_buffer(memory))
    low = 0 if sys.byteorder == "little" else 4
    limit = ctypes.byref(_Timespec(0, 50_000_000))   # bounded: 50 ms

    def wait(i: int, old: int) -> None:
        syscall(_SYS_FUTEX, base + 8 * i + low, _FUTEX_WAIT, old & 0x7FFFFFFF, limit, None, 0)

    def wake(i: int) -> None:
        syscall(_SYS_FUTEX, base + 8 * i + low, _FUTEX_WAKE, 1, None, None, 0)

    return wait, wake


def round_trips(mode: str, trips: int) -> tuple[float, float]:
    """(wall s, parent CPU s) of ``trips`` round trips woken by ``mode``."""
    memory = mmap.mmap(-1, mmap.PAGESIZE)
    words = memoryview(memory).cast("q")
    if mode == "futex":
        wait, wake = _futex_calls(memory)
    req_r, req_w = os.pipe()
    rep_r, rep_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: answer each request
        try:
            poller = select.poll()
            poller.register(req_r, select.POLLIN)
            seen = 0
            for _ in range(trips):
                while words[0] == seen:
                    if mode == "futex":
                        wait(0, seen)
                    elif mode == "pipe":
                        poller.poll(50)
                        os.read(req_r, 4096)
                seen = words[0]
                words[1] = seen
                if mode == "futex":
                    wake(1)
                elif mode == "pipe":
                    os.write(rep_w, b"w")
        finally:
            os._exit(0)
    poller = select.poll()
    poller.register(rep_r, select.POLLIN)
    w0, c0 = time.perf_counter(), time.process_time()
    for k in range(1, trips + 1):
        words[0] = k
        if mode == "futex":
            wake(0)
        elif mode == "pipe":
            os.write(req_w, b"w")
        while words[1] != k:
            if mode == "futex":
                wait(1, k - 1)
            elif mode == "pipe":
                poller.poll(50)
                os.read(rep_r, 4096)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    os.waitpid(pid, 0)
    for fd in (req_r, req_w, rep_r, rep_w):
        os.close(fd)
    return wall, cpu


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trips", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--load", type=int, default=0,
                   help="busy-loop processes run meanwhile (default %(default)s)")
    args = p.parse_args(argv)
    modes = ["pipe", "spin"] + (["futex"] if _SYS_FUTEX is not None else [])
    load = [subprocess.Popen([sys.executable, "-c", "while 1: pass"])
            for _ in range(args.load)]
    try:
        best: dict[str, tuple[float, float]] = {}
        for _ in range(args.repeat):
            for mode in modes:   # alternating, best of --repeat
                r = round_trips(mode, args.trips)
                if mode not in best or r[0] < best[mode][0]:
                    best[mode] = r
        load_average = os.getloadavg()[0]
    finally:
        for q in load:
            q.kill()
            q.wait()
    print(f"{args.trips} round trips, best of {args.repeat}; {args.load} busy loops, load "
          f"average {load_average:.2f}, {len(os.sched_getaffinity(0))} cores")
    for mode, (wall, cpu) in best.items():
        print(f"  {mode:6s} {1e6 * wall / args.trips:7.1f} us/round trip wall, "
              f"{1e6 * cpu / args.trips:6.1f} us parent CPU")


if __name__ == "__main__":
    main()
