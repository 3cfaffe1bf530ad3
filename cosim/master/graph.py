"""Evaluation schedule of a communication point, and detection of algebraic loops.

The dependency graph is built on **outputs**: output ``B.y`` depends on output
``A.x`` when an undelayed connection ``A.x -> B.u`` ends at an input ``u`` on which
``B.y`` depends directly (direct feedthrough; a component with a computation delay
has none).  A cycle in this graph is an algebraic loop.  The schedule is a
topological order of the outputs (ties broken by declaration order, and by
staying on the same component, so it is deterministic and short), cut into
stages: a stage evaluates one component, or solves one loop.  A component may
appear in several stages (e.g. a plant whose states feed a controller and whose
contact force depends on the controller's output): each evaluation uses the
inputs final at that moment, and the outputs it depends on are final.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = ["PortEdge", "Stage", "schedule"]


@dataclass(frozen=True)
class PortEdge:
    """An undelayed connection ``src.src_port -> dst.dst_port`` (component indices)."""

    src: int
    src_port: str
    dst: int
    dst_port: str


@dataclass(frozen=True)
class Stage:
    """One evaluation stage.

    Attributes
    ----------
    members : tuple of int
        The component evaluated, or the components of a loop (declaration order).
    is_loop : bool
        Whether the stage is an algebraic loop.
    tears : tuple of PortEdge
        For a loop: the connections inside it (their values are the loop variables).
    description : tuple of str
        For a loop: one cycle as ``component.port`` names, closed
        (``a.y, b.u, b.y, a.u, a.y``).
    finals : tuple of (int, str)
        The outputs ``(component, output)`` whose values are final after this stage.
    """

    members: tuple[int, ...]
    is_loop: bool = False
    tears: tuple[PortEdge, ...] = ()
    description: tuple[str, ...] = ()
    finals: tuple[tuple[int, str], ...] = ()


#: A node of the dependency graph: (component index, output name).
Node = tuple[int, str]


def _tarjan(nodes: list[Node], succ: dict[Node, list[Node]]) -> list[list[Node]]:
    index: dict[Node, int] = {}
    low: dict[Node, int] = {}
    on: set[Node] = set()
    stack: list[Node] = []
    out: list[list[Node]] = []
    counter = [0]

    def visit(v: Node) -> None:  # recursion depth bounded by the number of outputs (small)
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for v in nodes:
        if v not in index:
            visit(v)
    return out


def _cycle(scc: list[Node], succ: dict[Node, list[Node]], via: dict[tuple[Node, Node], PortEdge],
           names: Sequence[str]) -> tuple[str, ...]:
    """One closed cycle through the SCC, as port names."""
    members = set(scc)
    start = scc[0]
    parent: dict[Node, Node | None] = {start: None}
    frontier = [start]
    while frontier:  # breadth-first search back to start
        nxt = []
        for v in frontier:
            for w in succ[v]:
                if w not in members:
                    continue
                if w == start:
                    path: list[Node] = [v]
                    up = parent[v]
                    while up is not None:
                        path.append(up)
                        up = parent[up]
                    path.reverse()
                    path.append(start)
                    out = [f"{names[path[0][0]]}.{path[0][1]}"]
                    for a, b in itertools.pairwise(path):
                        e = via[(a, b)]
                        out += [f"{names[e.dst]}.{e.dst_port}", f"{names[b[0]]}.{b[1]}"]
                    return tuple(out)
                if w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    return tuple(f"{names[c]}.{o}" for c, o in scc)  # pragma: no cover - SCC has a cycle


def schedule(outputs: Sequence[Sequence[str]],
             feedthrough: Sequence[Mapping[str, frozenset[str]]],
             edges: Sequence[PortEdge], names: Sequence[str]) -> list[Stage]:
    """Return the evaluation stages of one communication point.

    Parameters
    ----------
    outputs : sequence of sequence of str
        Output names per component.
    feedthrough : sequence of mapping
        Per component: output -> inputs it depends on directly.
    edges : sequence of PortEdge
        Undelayed connections.
    names : sequence of str
        Component names (for loop descriptions).

    Returns
    -------
    list of Stage
        Every component with outputs appears in at least one stage.
    """
    nodes = [(c, o) for c, outs in enumerate(outputs) for o in outs]
    succ: dict[Node, list[Node]] = {v: [] for v in nodes}
    via: dict[tuple[Node, Node], PortEdge] = {}
    for e in edges:
        a = (e.src, e.src_port)
        for o in outputs[e.dst]:
            if e.dst_port in feedthrough[e.dst].get(o, ()):
                b = (e.dst, o)
                if b not in succ[a]:
                    succ[a].append(b)
                    via[(a, b)] = e
    sccs = _tarjan(nodes, succ)
    scc_of = {v: k for k, comp in enumerate(sccs) for v in comp}
    loops = {k for k, comp in enumerate(sccs)
             if len(comp) > 1 or comp[0] in succ[comp[0]]}
    csucc: list[set[int]] = [set() for _ in sccs]
    indeg = [0] * len(sccs)
    for a in nodes:
        for b in succ[a]:
            ka, kb = scc_of[a], scc_of[b]
            if ka != kb and kb not in csucc[ka]:
                csucc[ka].add(kb)
                indeg[kb] += 1
    preds: dict[Node, set[Node]] = {v: set() for v in nodes}
    for a in nodes:
        for b in succ[a]:
            preds[b].add(a)
    ready = [(sccs[k][0], k) for k in range(len(sccs)) if indeg[k] == 0]
    heapq.heapify(ready)
    stages: list[Stage] = []
    last: int | None = None
    while ready:
        # prefer a ready singleton of the component just evaluated (fewer evaluations)
        pick = None
        if last is not None:
            for idx, (_, k) in enumerate(ready):
                if k not in loops and sccs[k][0][0] == last:
                    pick = idx
                    break
        if pick is None:
            _, k = heapq.heappop(ready)
        else:
            _, k = ready.pop(pick)
            heapq.heapify(ready)
        comp = sccs[k]
        if k in loops:
            members = tuple(sorted({c for c, _ in comp}))
            inside = set(comp)
            tears = tuple(via[(a, b)] for a in comp for b in succ[a] if b in inside)
            tears = tuple(dict.fromkeys(tears))
            stages.append(Stage(members, True, tears, _cycle(comp, succ, via, names),
                                tuple(comp)))
            last = None
        else:
            c = comp[0][0]
            same = stages and not stages[-1].is_loop and stages[-1].members == (c,)
            if not same or any(p[0] == c for p in preds[comp[0]]):
                stages.append(Stage((c,), finals=(comp[0],)))
            else:
                prev = stages[-1]
                stages[-1] = Stage(prev.members, finals=prev.finals + (comp[0],))
            last = c
        for kk in sorted(csucc[k]):
            indeg[kk] -= 1
            if indeg[kk] == 0:
                heapq.heappush(ready, (sccs[kk][0], kk))
    return stages
