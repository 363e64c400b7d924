"""GUARDIAN's ``guardian`` subcommands as ``guardian --help`` lists them (entry points
``guardian.commands`` in pyproject.toml). Light on purpose: only the engine's plugin record, so
listing the commands imports neither PettingZoo nor torch; each command's module is imported
when it is called."""

from engine import Command

demo = Command(help="the main job: GUARDIAN norms on the Figure 5.1 scenario",
               register="learning.demo:register", extra="learning")
env = Command(help="run, render or benchmark GUARDIAN episodes", register="learning.cli:register",
              extra="learning")
train = Command(help="train BLUE (masked IQL drones or a QMIX HQ); resumable runs",
                register="learning.train:register", extra="learning")
evaluate = Command(help="evaluate a trained run or a baseline BLUE, with 95-percent intervals",
                   register="learning.evaluate:register", extra="learning")
experiments = Command(help="the chapter-5 experiment grid (Tables 5.1/C.1, Figures 5.3/5.4), "
                      "on a process pool or Ray", register="learning.experiments:register",
                      extra="learning")
