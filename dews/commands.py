"""DEWS's ``guardian dews`` subcommand as ``guardian --help`` lists it (entry point
``guardian.commands`` in pyproject.toml). Light on purpose: the classifiers, pandas and torch are
imported only when ``guardian dews ...`` is called."""

from engine import Command

dews = Command(help="DEWS: early threat prediction from drone trajectories", register="dews.cli:register",
               extra="dews")
