"""The highway testbed's ``guardian highway`` subcommand as ``guardian --help`` lists it (entry
point ``guardian.commands`` in pyproject.toml)."""

from engine import Command

highway = Command(help="run the chapter-4 highway testbed: one POSS per car per tick",
                  register="highway:register")
