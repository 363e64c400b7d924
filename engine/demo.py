"""The main job for now: solve a shipped scenario and show each agent's LSS and CASs.

The engine stays domain-free: the rule set and the scenario are data files of the ``norms``
package (``norms/guardian.norms`` and ``norms/scenarios/figure_5_1.lp``).
"""

from __future__ import annotations

from importlib import resources

from engine.program import load

DEFAULT_NORMS = "guardian.norms"
DEFAULT_SCENARIO = "scenarios/figure_5_1.lp"


def shipped(name: str):
    """Path of a file shipped in the ``norms`` package."""
    return resources.files("norms").joinpath(name)


def run_demo(norms: str = DEFAULT_NORMS, scenario: str = DEFAULT_SCENARIO) -> str:
    from engine.cli import format_answer

    with resources.as_file(shipped(norms)) as norms_path, resources.as_file(shipped(scenario)) as state_path:
        program = load(norms_path)
        answer = program.solve(state_path, mode="cas", explain=True)
    header = [
        f"guardian demo: {norms} on {scenario}",
        f"  {program.counts()['norms']} norms, {program.counts()['actions']} actions, "
        f"{program.counts()['constraints']} action constraints",
        "",
    ]
    return "\n".join(header) + format_answer(answer)
