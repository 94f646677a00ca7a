"""The order components step in: the Gauss-Seidel order derived from the connection
graph, respecting direct feedthrough (ModelStructure/Outputs dependencies), or the
scenario's own order checked; and the algebraic loops among the variables."""
from __future__ import annotations

from .components import Component, Connection
from .errors import ScenarioError
from .scenario import Scenario


def gauss_seidel_order(names: list[str], edges: list[tuple[str, str, bool]]) -> tuple[list[str], list[str]]:
    """Stepping order of components from the connection graph.

    ``edges`` are ``(source, target, feedthrough)``: ``feedthrough`` is True when the
    target input feeds one of the target's outputs directly, so the source must be
    stepped before the target. Edges without feedthrough are followed where the
    graph allows (a cycle of them is broken where the fewest predecessors are still
    waiting, ties in declaration order). A cycle of feedthrough edges is an
    algebraic loop: broken the same way, with a warning. Returns (order, warnings).
    """
    strong = {n: set() for n in names}
    weak = {n: set() for n in names}
    for s, t, ft in edges:
        if s == t:
            continue
        (strong if ft else weak)[t].add(s)
    order: list[str] = []
    broken: list[str] = []
    done: set[str] = set()
    while len(order) < len(names):
        pending = [n for n in names if n not in done]
        ready = [n for n in pending if strong[n] <= done]
        if not ready:
            n = min(pending, key=lambda n: (len(strong[n] - done), names.index(n)))
            broken.append(n)
            ready = [n]
        best = min(ready, key=lambda n: (len((weak[n] | strong[n]) - done), names.index(n)))
        order.append(best)
        done.add(best)
    warnings = []
    if broken:
        warnings.append(
            "algebraic loop through direct feedthrough (as the FMUs declare it: an output without "
            "'dependencies' depends on every input); Gauss-Seidel steps " + ", ".join(broken)
            + " with inputs from the previous step")
    return order, warnings


def _edges(components: dict[str, Component], connections: list[Connection]) -> list[tuple[str, str, bool]]:
    edges = []
    for c in connections:
        dst = components[c.target.component]
        ft = any(c.target.name in deps for deps in dst.feedthrough.values())
        edges.append((c.source.component, c.target.component, ft))
    return edges


def algebraic_loops(components: dict[str, Component], connections: list[Connection]) -> list[list[str]]:
    """Cycles of direct feedthrough at the level of variables: connection edges
    (output -> input) and each FMU's declared input -> output dependencies. A cycle is
    a real algebraic loop, which a fixed-step master can only break with a delay.
    Returns each loop once as a list of 'instance.variable' names."""
    graph: dict[str, set[str]] = {}
    for c in connections:
        graph.setdefault(c.source.ref, set()).add(c.target.ref)
    for comp in components.values():
        for out, ins in comp.feedthrough.items():
            for i in ins:
                graph.setdefault(f"{comp.name}.{i}", set()).add(f"{comp.name}.{out}")
    loops, seen_sets = [], set()
    state: dict[str, int] = {}   # 1 on the DFS stack, 2 done
    stack: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                cycle = stack[stack.index(m):]
                key = frozenset(cycle)
                if key not in seen_sets:
                    seen_sets.add(key)
                    loops.append(list(cycle))
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return loops


def _check_order(sc: Scenario, names: list[str]) -> list[str]:
    order = sc.order
    if sorted(order) != sorted(names):
        raise ScenarioError(sc.path, "$.algorithm.order",
                            f"order must list every component exactly once ({', '.join(names)}); got {', '.join(order)}")
    return list(order)



def stepping_order(sc: Scenario, components: dict[str, Component], connections: list[Connection]) -> list[str]:
    """The scenario's own order (checked to list every component once), or else the
    order derived from the connection graph (:func:`gauss_seidel_order`)."""
    names = list(components)
    if sc.order:
        return _check_order(sc, names)
    # the component-level order; whether a loop is real is decided per variable (algebraic_loops)
    order, _ = gauss_seidel_order(names, _edges(components, connections))
    return order


def loop_warnings(components: dict[str, Component], connections: list[Connection]) -> list[str]:
    """One warning per algebraic loop (:func:`algebraic_loops`)."""
    return ["algebraic loop through direct feedthrough (" + " -> ".join(loop + loop[:1])
            + "): the master breaks it with a one-step delay"
            for loop in algebraic_loops(components, connections)]
