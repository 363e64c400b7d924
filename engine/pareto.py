"""Pareto-optimal feasible status sets (Definitions 4.2-4.3): one POSS, the whole front, a check.

Method (multi-shot clingo over the ``fss`` part): find a feasible status set, then demand a
strict Pareto improvement until none exists — the last model is a POSS. For the front, record
each POSS's objective vector, forbid the region it weakly dominates, and repeat until no model
is left. Every objective is a ``#sum`` aggregate over the compiled ``_ot`` terms; bounds are
added as new program parts, temporary ones guarded by externals. Values are reported in the
user's orientation (what ``maximize``/``minimize`` named); internally higher is better.
"""

from __future__ import annotations

import itertools
from contextlib import closing
import math
import random
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Sequence

import clingo

from engine import limits, solver
from engine.compiler import ObjectiveInfo
from engine.diagnostics import SolveLimitError, StatusSetError
from engine.ground import format_status
from engine.limits import Budget, Limits

StatusAtom = tuple[str, str]
Term = tuple[int, StatusAtom]
_PART_NUMBERS = itertools.count(1)  # (scaled weight, status atom), one per ground instance


@dataclass
class Found:
    status_set: frozenset[StatusAtom]
    utilities: tuple[int, ...]  # higher is better, scaled


@dataclass
class Search:
    """The Pareto search of one group on a ground control (its ``_active`` external is on)."""

    control: clingo.Control
    group: str
    objectives: list[ObjectiveInfo]
    terms: dict[str, list[Term]]
    deadline: float | None
    timed_out: bool = False
    blocks: list[clingo.Symbol] = field(default_factory=list)
    budget: Budget = field(default_factory=lambda: Budget(Limits(time_limit=None)))

    # ------------------------------------------------------------ values
    def utilities(self, status_set: frozenset[StatusAtom]) -> tuple[int, ...]:
        out = []
        for objective in self.objectives:
            value = sum(w for w, atom in self.terms.get(objective.name, []) if atom in status_set)
            out.append(value if objective.sense == "maximize" else -value)
        return tuple(out)

    def values(self, utilities: Sequence[int]) -> dict[str, int | float]:
        """Utilities back to the user's orientation and units."""
        out: dict[str, int | float] = {}
        for objective, u in zip(self.objectives, utilities):
            value = Fraction(u if objective.sense == "maximize" else -u, objective.scale)
            out[objective.name] = int(value) if value.denominator == 1 else float(value)
        return out

    # ------------------------------------------------------------ constraints
    def _aggregate(self, objective: ObjectiveInfo) -> str:
        return f"#sum{{ W,K : _ot({objective.name},{self.group},W,K,O,A), _st(O,{self.group},A) }}"

    def _worse_or_equal(self, index: int, utility: int) -> str:
        """The aggregate literal 'objective ``index`` is no better than ``utility``'."""
        objective = self.objectives[index]
        value = utility if objective.sense == "maximize" else -utility
        op = "<=" if objective.sense == "maximize" else ">="
        return f"{self._aggregate(objective)} {op} {value}"

    def _strictly_worse(self, index: int, utility: int) -> str:
        objective = self.objectives[index]
        value = utility if objective.sense == "maximize" else -utility
        op = "<" if objective.sense == "maximize" else ">"
        return f"{self._aggregate(objective)} {op} {value}"

    def _add(self, rules: list[str]) -> clingo.Symbol:
        """Ground ``rules`` in a new part, guarded by a fresh external that starts true.
        Part and guard names are unique per process: several searches share one control."""
        number = next(_PART_NUMBERS)
        guard = clingo.Function("_guard", [clingo.Number(number)])
        name = f"_step{number}"
        body = "\n".join([f"#external {guard}."] + [f":- {guard}, {rule}." for rule in rules])
        self.control.add(name, [], body)
        self.control.ground([(name, [])])
        self.control.assign_external(guard, True)
        return guard

    def _drop(self, guard: clingo.Symbol) -> None:
        self.control.release_external(guard)

    def require_improvement(self, utilities: Sequence[int]) -> clingo.Symbol:
        """Models must be at least as good everywhere and strictly better somewhere."""
        rules = [self._strictly_worse(i, u) for i, u in enumerate(utilities)]
        rules.append(", ".join(self._worse_or_equal(i, u) for i, u in enumerate(utilities)))
        return self._add(rules)

    def block_dominated(self, utilities: Sequence[int]) -> None:
        """Forbid everything the point weakly dominates (including its own vector)."""
        self.blocks.append(self._add([", ".join(self._worse_or_equal(i, u) for i, u in enumerate(utilities))]))

    def require_exactly(self, utilities: Sequence[int]) -> clingo.Symbol:
        rules = []
        for i, u in enumerate(utilities):
            rules += [self._strictly_worse(i, u), self._strictly_worse_inverse(i, u)]
        return self._add(rules)

    def _strictly_worse_inverse(self, index: int, utility: int) -> str:
        objective = self.objectives[index]
        value = utility if objective.sense == "maximize" else -utility
        op = ">" if objective.sense == "maximize" else "<"
        return f"{self._aggregate(objective)} {op} {value}"

    # ------------------------------------------------------------ solving
    def one_model(self) -> frozenset[StatusAtom] | None:
        """One feasible status set under the current constraints (None: none, or out of time)."""
        self.control.configuration.solve.models = 1
        found: list[frozenset[StatusAtom]] = []

        def keep(model: clingo.Model) -> None:
            found.append(frozenset(solver._status_atoms(solver.shown(model))))

        handle = self.control.solve(on_model=keep, async_=True)
        try:
            # In slices: clingo's wait() with a huge timeout returns at once, and Ctrl-C must get through.
            if not limits.wait_solved(handle, self.deadline):
                self.timed_out = True
        finally:
            handle.cancel()
            handle.get()
        return found[0] if found else None

    def improve(self, start: frozenset[StatusAtom]) -> tuple[Found, bool]:
        """Climb to a POSS from ``start``; the flag is False when time ran out first."""
        best = Found(start, self.utilities(start))
        while True:
            guard = self.require_improvement(best.utilities)
            model = self.one_model()
            self._drop(guard)
            if model is None:
                return best, not self.timed_out
            best = Found(model, self.utilities(model))

    def poss(self) -> tuple[Found, bool] | None:
        start = self.one_model()
        if start is None:
            return None
        return self.improve(start)

    def front(self, max_points: int) -> tuple[list[Found], bool]:
        points: list[Found] = []
        while True:
            start = self.one_model()
            if start is None:
                return points, not self.timed_out
            point, proven = self.improve(start)
            if not proven:
                return points, False
            points.append(point)
            if len(points) > max_points:
                raise SolveLimitError(f"the Pareto front of {self.group} has more than {max_points} points; "
                                      "raise --max-front")
            self.block_dominated(point.utilities)

    def all_with(self, utilities: Sequence[int], limit: int) -> list[frozenset[StatusAtom]]:
        """Every feasible status set with exactly this objective vector (blocks switched off)."""
        for block in self.blocks:
            self.control.assign_external(block, False)
        guard = self.require_exactly(utilities)
        self.control.configuration.solve.models = limit + 1
        self.control.configuration.solve.project = "no"  # models correspond one-to-one to status sets
        sets: list[frozenset[StatusAtom]] = []
        with closing(limits.models(self.control, self.budget, "listing the front's status sets")) as each:
            for model in each:
                sets.append(frozenset(solver._status_atoms(solver.shown(model))))
        self._drop(guard)
        for block in self.blocks:
            self.control.assign_external(block, True)
        if len(sets) > limit:
            raise SolveLimitError(f"more than {limit} status sets share one objective vector; raise --max-status-sets")
        return sets


# ---------------------------------------------------------------- reading the compiled terms


def objective_terms(control: clingo.Control) -> dict[str, dict[str, list[Term]]]:
    """group -> objective -> terms, from the ground ``_ot`` facts."""
    out: dict[str, dict[str, list[Term]]] = {}
    from engine.compiler import CONST_OP

    for atom in control.symbolic_atoms.by_signature("_ot", 6):
        name, group, weight, _, op, action = solver._split_args(str(atom.symbol)[4:-1])
        out.setdefault(group, {}).setdefault(name, []).append((int(weight), (CONST_OP[op], action)))
    return out


def describe(search: Search, found: Found) -> dict:
    return {
        "status_set": sorted(format_status(a) for a in found.status_set),
        "cas": sorted(a for op, a in found.status_set if op == "Do"),
        "objectives": search.values(found.utilities),
    }


# ---------------------------------------------------------------- choosing one POSS (section 4.8)


def choose(front: list[dict], spec: str, objectives: list[ObjectiveInfo]) -> int:
    """Index of the chosen front point. ``random[:seed]``, ``weighted:name=w,...``,
    ``centrality[:betweenness|pagerank][:seed]``; deterministic for a given spec."""
    check_choice(spec)
    if not front:
        raise ValueError("nothing to choose from: the front is empty")
    kind, _, rest = spec.partition(":")
    vectors = [[_utility(p["objectives"][o.name], o) for o in objectives] for p in front]
    if kind == "random":
        return random.Random(int(rest) if rest else 0).randrange(len(front))
    if kind == "weighted":
        weights = _weights(rest, objectives)
        scores = [sum(weights.get(o.name, 0.0) * v for o, v in zip(objectives, vec)) for vec in vectors]
        return max(range(len(front)), key=lambda i: (scores[i], -i))
    if kind == "centrality":
        return _central(vectors, rest)
    raise StatusSetError(f"unknown --choose method {spec!r}: use random[:seed], weighted:name=w,... or centrality")


def check_choice(spec: object) -> None:
    """Refuse a ``choose`` spec that is not well formed, before any front is computed."""
    if not isinstance(spec, str):
        raise StatusSetError(f"--choose expects a text such as random:7, got {spec!r}")
    kind, _, rest = spec.partition(":")
    if kind == "random" and rest and not rest.isdigit():
        raise StatusSetError(f"--choose random:SEED needs a non-negative integer seed, got {rest!r}")
    if kind == "centrality":
        unknown = [p for p in rest.split(":") if p and p not in ("betweenness", "pagerank") and not p.isdigit()]
        if unknown:
            raise StatusSetError(f"--choose centrality[:betweenness|pagerank][:SEED]: cannot read {unknown[0]!r}")
    if kind not in ("random", "weighted", "centrality"):
        raise StatusSetError(f"unknown --choose method {spec!r}: use random[:seed], weighted:name=w,... or centrality")


def _utility(value: float, objective: ObjectiveInfo) -> float:
    return value if objective.sense == "maximize" else -value


def _weights(text: str, objectives: list[ObjectiveInfo]) -> dict[str, float]:
    names = {o.name for o in objectives}
    weights: dict[str, float] = {}
    for pair in filter(None, text.split(",")):
        name, sep, value = pair.partition("=")
        if not sep or name.strip() not in names:
            raise StatusSetError(f"--choose weighted needs name=weight with names among {sorted(names)}, got {pair!r}")
        try:
            weights[name.strip()] = float(value)
        except ValueError:
            raise StatusSetError(f"weight {value!r} is not a number") from None
        if not math.isfinite(weights[name.strip()]):
            raise StatusSetError(f"weight {value!r} is not a finite number")
    return weights


def _central(vectors: list[list[float]], options: str) -> int:
    """Cluster the front, take each cluster's pseudo-centroid, pick the most central one."""
    import networkx as nx
    import numpy as np

    parts = [p for p in options.split(":") if p]
    measure = "pagerank" if "pagerank" in parts else "betweenness"
    seed = next((int(p) for p in parts if p.isdigit()), 0)
    points = np.asarray(vectors, dtype=float)
    if len(points) <= 2:
        return 0
    k = min(len(points), max(2, int(math.ceil(math.sqrt(len(points))))))
    labels = _kmeans(points, k, seed)
    centroids = []
    for label in sorted(set(labels)):
        members = np.flatnonzero(labels == label)
        spread = [np.linalg.norm(points[members] - points[m], axis=1).sum() for m in members]
        centroids.append(int(members[int(np.argmin(spread))]))
    graph = nx.Graph()
    for i, a in enumerate(centroids):
        for b in centroids[i + 1:]:
            graph.add_edge(a, b, weight=float(np.linalg.norm(points[a] - points[b])) or 1e-9)
    if graph.number_of_nodes() < 2:
        return centroids[0]
    scores = nx.pagerank(graph, weight="weight") if measure == "pagerank" else \
        nx.betweenness_centrality(graph, weight="weight")
    if measure == "betweenness" and not any(scores.values()):
        scores = nx.pagerank(graph, weight="weight")
    return max(sorted(scores), key=lambda n: scores[n])


def _kmeans(points, k: int, seed: int, restarts: int = 10):
    """Cluster labels of k-means (k-means++ starts, the best of ``restarts`` runs by inertia, as
    scikit-learn's ``n_init``), with SciPy's ``kmeans2`` so the engine needs no scikit-learn."""
    import warnings

    import numpy as np
    from scipy.cluster.vq import kmeans2

    rng = np.random.default_rng(seed)
    best_inertia, best_labels = np.inf, None
    for _ in range(restarts):
        with warnings.catch_warnings():  # an empty cluster is harmless here: fewer pseudo-centroids
            warnings.simplefilter("ignore")
            centres, labels = kmeans2(points, k, minit="++", rng=rng)
        inertia = float(((points - centres[labels]) ** 2).sum())
        if inertia < best_inertia:
            best_inertia, best_labels = inertia, labels
    return best_labels


# ---------------------------------------------------------------- monotonicity (Definition 4.2)


def monotonicity(objective, params: dict[str, Fraction]) -> str | None:
    """What the weights' signs prove about the objective *as optimised* (higher is better)."""
    from engine.language import ast

    signs = set()
    for element in objective.elements:
        weight = element.weight
        if weight is None:
            signs.add(1)
        elif isinstance(weight, ast.Num):
            signs.add((weight.value > 0) - (weight.value < 0))
        elif isinstance(weight, ast.Const) and weight.name in params:
            value = params[weight.name]
            signs.add((value > 0) - (value < 0))
        else:
            return None  # a state-dependent weight: its sign is not known statically
    signs.discard(0)
    if len(signs) > 1:
        return None
    positive = signs != {-1}
    if objective.sense == "minimize":
        positive = not positive
    strong = all(e.literal.op == "Do" for e in objective.elements)
    kind = "monotonic" if positive else "anti-monotonic"
    return f"{'strongly' if strong else 'weakly'} {kind}"


__all__ = ["Search", "Found", "choose", "monotonicity", "objective_terms", "describe"]
