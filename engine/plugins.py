"""Subcommands that consumers add to ``guardian``, found through the ``guardian.commands`` entry points.

A consumer declares each command in its ``pyproject.toml``::

    [project.entry-points."guardian.commands"]
    env = "learning.commands:env"

where ``learning.commands`` is a light module (standard library and this module only) holding a
:class:`Command`: the one-line help ``guardian --help`` prints, and the ``"module:function"`` that
adds the full subparser. That function's module (which may import torch) is imported only when
the command itself is called, so ``guardian --help`` costs one small import per consumer.

Views that consumers add to ``guardian studio`` are found the same way, through the
``guardian.studio_views`` entry points, each naming a :class:`StudioView` record; its handler
module is imported only when the studio draws the view (engine/studio/views.py says what a
handler provides).
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass
from typing import Callable

GROUP = "guardian.commands"
VIEW_GROUP = "guardian.studio_views"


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


@dataclass(frozen=True)
class StudioView:
    """One view of ``guardian studio`` as its consumer declares it (a map of the state, ...)."""

    title: str  # the name the page shows
    handler: str  # "module" or "module:object" with applies/scene/detail (engine/studio/views.py)
    extra: str | None = None  # the pip extra whose packages the handler needs

    def load(self, name: str) -> object:
        """The handler, importing its module now."""
        module_name, _, attribute = self.handler.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if self.extra and err.name and not module_name.startswith(err.name):
                raise PluginError(f"the studio view {name!r} needs the '{self.extra}' extra "
                                  f"(pip install 'guardian[{self.extra}]'): no module named {err.name!r}") from None
            raise
        return getattr(module, attribute) if attribute else module


def discover(reserved: frozenset[str] = frozenset()) -> dict[str, Command]:
    """The registered commands by name, skipping (with a warning) names the engine uses itself
    and entry points that do not name a :class:`Command`."""
    return _discover(GROUP, Command, "command", reserved)


def discover_views() -> dict[str, StudioView]:
    """The registered studio views by name (broken or mistyped entry points skipped, with a warning)."""
    return _discover(VIEW_GROUP, StudioView, "studio view")


def _discover(group: str, record: type, what: str, reserved: frozenset[str] = frozenset()) -> dict:
    from importlib.metadata import entry_points  # only when a plugin may be used

    found: dict = {}
    for point in sorted(entry_points(group=group), key=lambda p: p.name):
        if point.name in reserved or point.name in found:
            _warn(f"ignoring the plugin {what} {point.name!r} of {point.value}: the name is taken")
            continue
        try:
            loaded = point.load()
        except Exception as err:  # one broken plugin must not take the whole CLI (or studio) down
            _warn(f"ignoring the plugin {what} {point.name!r}: {point.value} does not load ({err})")
            continue
        if not isinstance(loaded, record):
            _warn(f"ignoring the plugin {what} {point.name!r}: {point.value} is not an engine.plugins.{record.__name__}")
            continue
        found[point.name] = loaded
    return found


def _warn(message: str) -> None:
    print(f"guardian: warning: {message}", file=sys.stderr)
