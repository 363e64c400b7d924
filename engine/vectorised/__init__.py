"""The vectorised backend: Definition 4.1's CAS test evaluated with numpy, no clingo call.

**The fragment it accepts** (checked when the backend is built, :class:`Vectorised`):

- no status literals (``done``/``permitted``/... of the program's own agents) in the bodies of
  ``define`` rules, norms or action declarations;
- no invariants (condition 8 reads ``conc(X, S)``; effects are never evaluated here);
- ``define`` rules stratified (no recursion through negation);
- every action has an agent (its first argument), every action constraint speaks about one
  agent and has at least one ``do`` literal and only ``do`` status literals;
- and at run time: integers below 2**40, no arithmetic or order comparison on symbols, no
  fractional value where an integer is needed, no division involving fractional params, and
  states given as a Python mapping.

Inside it the least status set of every agent follows from one bottom-up evaluation of the rules
over the state facts, and an action set ``X`` of an agent is a CAS iff (docs/semantics.md, "A CAS
test that needs no enumeration") the LSS is not bottom, ``Do(LSS) <= X``, every action of ``X``
is in the agent's domain, has its precondition and is not forbidden, and ``X`` satisfies every
action constraint (whose state literals are read in the current state ``S``).  Anything outside
raises :class:`engine.OutsideFragment`; ``Program.which_cas(backend="auto")`` then answers with
clingo.  tests/test_differential.py checks this backend against clingo and brute force.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from engine.diagnostics import OutsideFragment
from engine.facts import mapping_to_text

from .evaluator import (StateEvaluation, VecProgram, evaluation_cas_entries,
                        evaluation_which_cas)

__all__ = ["Evaluation", "Vectorised"]


class Vectorised:
    """The vectorised CAS test of one loaded program (``Program.vectorised()`` hands it out and
    keeps it: compiled plans and interned symbols are reused across states).

    States are mappings ``predicate -> rows``, each argument an int or a term's text (as
    ``Program.solve`` takes them; ``evaluate``, ``single_cas`` and ``norm_heads``, the per-step
    calls of a consumer's own adapter, check only the types of the arguments).  Raises
    :class:`engine.OutsideFragment` for a program or a request outside the fragment (module
    docstring).  A consumer that needs several answers about one state (the CASs of its agents
    and the heads of the norms) asks :meth:`evaluate` once and reads them all from the
    :class:`Evaluation`: the state's rules are then evaluated once."""

    def __init__(self, program: Any) -> None:
        self._vp = VecProgram(program)
        self.norms = [n.name for n in self._vp.ref.norms]

    def use_compiled_joins(self, on: bool = True) -> bool:
        """Join keys with numba's compiled loops (:mod:`engine.vectorised.joins`: the same
        answers, in the same order, in fewer calls) from now on, or not; returns whether they
        are on.  They stay off where numba is absent or ``GUARDIAN_NUMBA=0``.  Worth it for a
        consumer that evaluates many states (the first use imports numba and loads, or
        compiles, the kernels: ~0.3 s, or seconds with an empty cache)."""
        from . import joins

        self._vp.joins = joins.kernels() if on and joins.available() else None
        return self._vp.joins is not None

    def evaluate(self, state: Mapping[str, Iterable[Sequence[Any]]]) -> "Evaluation":
        """The state's facts, define rules, action domains, preconditions and norm bodies
        evaluated once; the :class:`Evaluation` answers ``single_cas``, ``norm_heads`` and
        ``which_cas`` of this state from it (the state's rows are read at this call: change
        them afterwards and the evaluation does not see it)."""
        return Evaluation(self, StateEvaluation(self._vp, _mapping(state)))

    def which_cas(self, state: Mapping[str, Iterable[Sequence[Any]]] | None = None,
                  agents: Iterable[str] | None = None,
                  candidates: Mapping[str, Iterable[Iterable[str]]] | None = None
                  ) -> dict[str, list[list[str]]]:
        """``Program.which_cas``'s answer (same arguments, same order of candidates); agents and
        actions must be given in clingo's text form (``Program.which_cas`` normalises them). The
        state is validated as the clingo backend validates it (:class:`engine.StateError`)."""
        mapping_to_text(_mapping(state))  # the strict reader: refuses what clingo would refuse
        return self.evaluate(state).which_cas(agents, candidates)

    def single_cas(self, state: Mapping[str, Iterable[Sequence[Any]]],
                   singles: Mapping[str, Sequence[str]], ignore: Iterable[str] = ()
                   ) -> dict[str, set[str] | None]:
        """:meth:`Evaluation.single_cas` of ``state``."""
        return self.evaluate(state).single_cas(singles, ignore)

    def norm_heads(self, state: Mapping[str, Iterable[Sequence[Any]]]
                   ) -> dict[str, dict[str, set[str]]]:
        """:meth:`Evaluation.norm_heads` of ``state``."""
        return self.evaluate(state).norm_heads()


class Evaluation:
    """One state evaluated by :meth:`Vectorised.evaluate`: every question below is answered
    from the same evaluation of the state's rules (each part is worked out on first use and
    kept, so asking twice costs nothing more)."""

    def __init__(self, backend: Vectorised, evaluated: StateEvaluation) -> None:
        self.norms = backend.norms
        self._se = evaluated
        self._heads: dict[str, dict[str, set[str]]] | None = None

    def single_cas(self, singles: Mapping[str, Sequence[str]], ignore: Iterable[str] = ()
                   ) -> dict[str, set[str] | None]:
        """Per agent of ``singles``: which of its single actions (action texts) are CASs up to the
        actions named in ``ignore``, and ``""`` when the CAS without any other action is.  An
        action named in ``ignore`` may be added to a CAS (when it has its precondition and is not
        forbidden) and is left out when the CAS is compared with a candidate, so ``{a, i(..)}``
        counts for ``a``.  ``None`` for an agent with no feasible status set."""
        return evaluation_cas_entries(self._se, list(singles), singles, tuple(ignore))

    def norm_heads(self) -> dict[str, dict[str, set[str]]]:
        """Norm name -> agent -> the ground head actions (texts) of the norm's instances whose
        body holds in the state (a head variable the body leaves free ranges over the action's
        domain, as in the least status set).  The caller gets its own sets."""
        if self._heads is None:
            self._heads = self._read_heads()
        return {name: {agent: set(acts) for agent, acts in by_agent.items()}
                for name, by_agent in self._heads.items()}

    def _read_heads(self) -> dict[str, dict[str, set[str]]]:
        syms = self._se.vp.syms
        text, parts = syms.text, syms.parts
        out: dict[str, dict[str, set[str]]] = {name: {} for name in self.norms}
        for name, ids in zip(self.norms, self._se.heads):
            by_agent = out[name]
            for k in ids.tolist():
                part = parts.get(k)
                if part and part[1]:
                    by_agent.setdefault(text(part[1][0]), set()).add(text(k))
        return out

    def which_cas(self, agents: Iterable[str] | None = None,
                  candidates: Mapping[str, Iterable[Iterable[str]]] | None = None
                  ) -> dict[str, list[list[str]]]:
        """``Vectorised.which_cas`` of this state, without its validation of the state."""
        return evaluation_which_cas(self._se, agents, candidates)


def _mapping(state: Any) -> Mapping[str, Iterable[Sequence[Any]]]:
    if state is None:
        return {}
    if not isinstance(state, Mapping):
        raise OutsideFragment("the vectorised backend reads states given as a Python mapping")
    return state
