"""The ``guardian studio`` subcommand as ``guardian --help`` lists it (entry point
``guardian.commands`` in pyproject.toml): standard library and engine.plugins only."""

from engine.plugins import Command

studio = Command(help="serve a local page to edit a rule set, see its diagnostics and solve states",
                 register="engine.studio.cli:register", extra="studio")
