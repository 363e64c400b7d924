"""GUARDIAN's ``guardian`` subcommands as ``guardian --help`` lists them (entry points
``guardian.commands`` in pyproject.toml). Light on purpose: only the engine's plugin record, so
listing the commands imports neither PettingZoo nor torch; each command's module is imported
when it is called."""

from engine import Command

demo = Command(help="the main job: GUARDIAN norms on the Figure 5.1 scenario",
               register="learning.demo:register", extra="learning")
env = Command(help="run, render or benchmark GUARDIAN episodes", register="learning.cli:register",
              extra="learning")
