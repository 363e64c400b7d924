"""``guardian demo``, the main job for now: GUARDIAN's norms on the Figure 5.1 scenario, each BLUE
drone's least status set (with the norms behind each atom) and its concurrent action sets.

The rule set and the scenario are data files of the ``norms`` package (``norms/guardian.norms``
and ``norms/scenarios/figure_5_1.lp``); the demo uses only the engine's public API.
"""

from __future__ import annotations

import argparse
from importlib import resources

import engine

DEFAULT_NORMS = "guardian.norms"
DEFAULT_SCENARIO = "scenarios/figure_5_1.lp"


def shipped(name: str):
    """Path of a file shipped in the ``norms`` package."""
    return resources.files("norms").joinpath(name)


def run_demo(norms: str = DEFAULT_NORMS, scenario: str = DEFAULT_SCENARIO) -> str:
    with resources.as_file(shipped(norms)) as norms_path, resources.as_file(shipped(scenario)) as state_path:
        program = engine.load(norms_path)
        answer = program.solve(state_path, mode="cas", explain=True)
    counts = program.counts()
    header = [
        f"guardian demo: {norms} on {scenario}",
        f"  {counts['norms']} norms, {counts['actions']} actions, {counts['constraints']} action constraints",
        "",
    ]
    return "\n".join(header) + engine.format_answer(answer)


def cmd_demo(args: argparse.Namespace) -> int:
    print(run_demo())
    return 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``guardian demo``."""
    from learning.commands import demo as command

    parser = subparsers.add_parser("demo", help=command.help, description=__doc__.split("\n\n")[0])
    parser.set_defaults(run=cmd_demo)
    return parser
