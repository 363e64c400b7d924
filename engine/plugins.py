"""Subcommands that consumers add to ``guardian``, found through the ``guardian.commands`` entry points.

A consumer declares each command in its ``pyproject.toml``::

    [project.entry-points."guardian.commands"]
    env = "learning.commands:env"

where ``learning.commands`` is a light module (standard library and this module only) holding a
:class:`Command`: the one-line help ``guardian --help`` prints, and the ``"module:function"`` that
adds the full subparser. That function's module (which may import torch) is imported only when
the command itself is called, so ``guardian --help`` costs one small import per consumer.
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass
from typing import Callable

GROUP = "guardian.commands"


class PluginError(Exception):
    """A registered command that cannot be loaded here (a missing extra, a broken plugin)."""


@dataclass(frozen=True)
class Command:
    """One ``guardian`` subcommand as its consumer declares it."""

    help: str  # the line ``guardian --help`` shows
    register: str  # "module:function"; function(subparsers) adds the command's subparser
    extra: str | None = None  # the pip extra whose packages the command needs

    def load(self, name: str) -> Callable:
        """The register function, importing its module now."""
        module_name, _, attribute = self.register.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            raise self.missing_extra(name, err) or err
        return getattr(module, attribute)

    def missing_extra(self, name: str, err: ModuleNotFoundError) -> PluginError | None:
        """The error to show when ``err`` (raised loading or running the command) is a package
        of the command's extra that is not installed; None when it is a bug of the plugin (a
        module of its own package is missing) or the command names no extra."""
        package = self.register.split(".")[0].split(":")[0]
        missing = err.name or ""
        if not self.extra or not missing or missing == package or missing.startswith(package + "."):
            return None
        return PluginError(f"guardian {name} needs the '{self.extra}' extra "
                           f"(pip install 'guardian[{self.extra}]'): no module named {missing!r}")


def discover(reserved: frozenset[str] = frozenset()) -> dict[str, Command]:
    """The registered commands by name, skipping (with a warning) names the engine uses itself
    and entry points that do not name a :class:`Command`."""
    from importlib.metadata import entry_points  # only when a plugin command may be called

    found: dict[str, Command] = {}
    for point in sorted(entry_points(group=GROUP), key=lambda p: p.name):
        if point.name in reserved or point.name in found:
            _warn(f"ignoring the plugin command {point.name!r} of {point.value}: the name is taken")
            continue
        try:
            command = point.load()
        except Exception as err:  # one broken plugin must not take the whole CLI down
            _warn(f"ignoring the plugin command {point.name!r}: {point.value} does not load ({err})")
            continue
        if not isinstance(command, Command):
            _warn(f"ignoring the plugin command {point.name!r}: {point.value} is not an engine.plugins.Command")
            continue
        found[point.name] = command
    return found


def _warn(message: str) -> None:
    print(f"guardian: warning: {message}", file=sys.stderr)
