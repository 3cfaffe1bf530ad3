"""Summarise a per-test CPU profile written by ``bench/pytest_cpu_profile.py``.

Run ``python bench/cpu_profile_report.py cpu_profile.tsv [--top 40] [--against OLD.tsv]``:
the total CPU (the pytest process, its children), the CPU per test file, the costliest
tests, and with ``--against`` the change per file from an earlier profile.
"""

from __future__ import annotations

import argparse
import collections
import csv


def read_profile(path: str) -> dict[str, tuple[float, float, float]]:
    """``{nodeid: (self s, children s, wall s)}`` of a profile file."""
    with open(path, newline="") as f:
        return {row["nodeid"]: (float(row["self_s"]), float(row["children_s"]),
                                float(row["wall_s"]))
                for row in csv.DictReader(f, delimiter="\t")}


def read_system(path: str) -> tuple[float, float] | None:
    """The system seconds of the pytest process and of its children over all tests, or
    ``None`` for a profile written before the plugin recorded them."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    if not rows or "self_sys_s" not in rows[0]:
        return None
    return (sum(float(r["self_sys_s"]) for r in rows),
            sum(float(r["children_sys_s"]) for r in rows))


def per_file(profile: dict[str, tuple[float, float, float]]) -> dict[str, float]:
    """CPU seconds (self + children) per test file."""
    files: dict[str, float] = collections.defaultdict(float)
    for nodeid, (s, c, _) in profile.items():
        files[nodeid.split("::")[0]] += s + c
    return dict(files)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("profile")
    p.add_argument("--top", type=int, default=40)
    p.add_argument("--against", help="an earlier profile to compare with, per file")
    args = p.parse_args(argv)
    prof = read_profile(args.profile)
    self_s = sum(v[0] for v in prof.values())
    child_s = sum(v[1] for v in prof.values())
    wall_s = sum(v[2] for v in prof.values())
    print(f"{len(prof)} tests: {self_s + child_s:.1f} s CPU ({self_s:.1f} s pytest, "
          f"{child_s:.1f} s children), {wall_s:.1f} s wall")
    system = read_system(args.profile)
    if system is not None:
        print(f"  of which system (kernel) time: {system[0]:.1f} s pytest, "
              f"{system[1]:.1f} s children")
    for limit in (1.0, 0.5):
        big = [v[0] + v[1] for v in prof.values() if v[0] + v[1] >= limit]
        print(f"  tests of >= {limit:g} s CPU: {len(big)}, {sum(big):.1f} s")
    files = per_file(prof)
    old = per_file(read_profile(args.against)) if args.against else {}
    print(f"\nper file (top {args.top}):")
    for name, cpu in sorted(files.items(), key=lambda kv: -kv[1])[:args.top]:
        change = f"  (was {old.get(name, 0.0):6.1f})" if args.against else ""
        print(f"  {cpu:7.1f} s  {name}{change}")
    print(f"\ntests (top {args.top}):")
    for nodeid, (s, c, w) in sorted(prof.items(), key=lambda kv: -(kv[1][0] + kv[1][1]))[
            :args.top]:
        print(f"  {s + c:6.2f} s CPU ({s:5.2f} + {c:5.2f} children, {w:6.2f} s wall)  {nodeid}")


if __name__ == "__main__":
    main()
