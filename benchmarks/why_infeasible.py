"""`guardian explain --why-infeasible`: before (deletion) and after (unsatisfiable cores), CPU time.

Before: the minimal clash by deletion on the rule set, a fresh program and solve per norm,
constraint and invariant, one pass (``engine.clash.reference_clash``, what the command did
before), and the state repairs it searched then, one solve per state fact removed. After:
``engine.explain.why_infeasible``: one guarded grounding, cores shrunk under assumptions (up to
five minimal clashes), and the smallest changes (removals and additions) by one optimisation.
Both are timed in this process (CPU seconds, and wall seconds of the totals), side by side, on:

* GUARDIAN's HQ-order clash (norms/guardian.test, scenario hq_against_the_norms): the HQ orders
  B1 to fire at a disarmed R1, norm 3 obliges what norm 2 forbids;
* the tutorial's first rule set (docs/tutorial.md, section 2): a municipality operator meets a
  drone scoring 90, the permission `score` clashes with `police_only`.

    python benchmarks/why_infeasible.py            # both cases, before and after
    python benchmarks/why_infeasible.py --quick    # CI size: the tutorial case only
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import engine  # noqa: E402
from engine import clash, explain  # noqa: E402
from engine.facts import read_facts, state_to_text  # noqa: E402

TUTORIAL = ROOT / "docs" / "tutorial.md"


def tutorial_case():
    """The tutorial's first airport.norms (before the fix) and its municipality.lp."""
    text = TUTORIAL.read_text()
    rules = re.search(r"^```norms file=airport.norms\n(.*?)^```$", text, re.S | re.M).group(1)
    state = re.search(r"^```text file=municipality.lp\n(.*?)^```$", text, re.S | re.M).group(1)
    return engine.load(rules), state, "m1"


def hq_case():
    state = (ROOT / "norms" / "scenarios" / "figure_5_1.lp").read_text()
    for fact in ("has_payload(r1).", "immediate_threat(r1).", "payload(r1,2)."):
        state = state.replace(fact, "")
    return engine.load(ROOT / "norms" / "guardian.norms"), state + "\npayload(r1,0). comm_consistent(b1).\n", "b1"


def removal_repairs_before(program, state, agent: str) -> list[str]:
    """The repair search before: each state fact removed in turn, one solve each."""
    facts = [f"{symbol}." for symbol in read_facts(state_to_text(state))]
    found = []
    for fact in facts:
        result = program.solve(" ".join(f for f in facts if f != fact), mode="cas", limit=1).agents.get(agent)
        if result is not None and result.feasible:
            found.append(fact[:-1])
    return found


def cpu(work):
    start = time.process_time()
    result = work()
    return time.process_time() - start, result


def cpu_and_wall(work):
    start = time.perf_counter()
    seconds, result = cpu(work)
    return seconds, time.perf_counter() - start, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the tutorial case only (CI)")
    args = parser.parse_args()
    cases = [("tutorial: municipality, score 90", *tutorial_case())]
    if not args.quick:
        cases.insert(0, ("GUARDIAN HQ-order clash", *hq_case()))
    print("| case | items | state facts | before: clash s | before: repairs s | after: clashes s "
          "| after: repairs s | after total s | speed-up | before wall s | after wall s "
          "| deletion's clash among the cores' |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, program, state, agent in cases:
        items = sum(1 for i in program.normfile.items if isinstance(i, clash.GUARDED_KINDS))
        facts = len(read_facts(state_to_text(state)))
        clash_before, clash_wall, reference = cpu_and_wall(
            lambda: clash.reference_clash(program, state, agent, fixpoint=False))
        repairs_before, repairs_wall, _ = cpu_and_wall(lambda: removal_repairs_before(program, state, agent))
        clashes_after, found = cpu(lambda: clash.minimal_clashes(program, state, agent))
        repairs_after, _ = cpu(lambda: clash.smallest_repairs(program, state, agent))
        total, wall, result = cpu_and_wall(lambda: explain.why_infeasible(program, state, agent))
        same = "yes" if set(reference) in [set(f) for f in found] else "no"
        before = clash_before + repairs_before
        print(f"| {name} | {items} | {facts} | {clash_before:.2f} | {repairs_before:.2f} | {clashes_after:.2f} "
              f"| {repairs_after:.2f} | {total:.2f} | {before / total:.0f}x | {clash_wall + repairs_wall:.2f} "
              f"| {wall:.2f} | {same} |")
        print(f"\n{result.text()}\n", file=sys.stderr)


if __name__ == "__main__":
    main()
