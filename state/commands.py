"""STATE's ``guardian state`` subcommand as ``guardian --help`` lists it (entry point
``guardian.commands``). Light on purpose: torch is imported only when ``guardian state ...`` runs."""

from engine import Command

state = Command(help="STATE: threat-conditioned synthesis of drone trajectories", register="state.cli:register",
                extra="state")
