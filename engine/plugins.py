"""Subcommands that consumers add to ``guardian``, found through the ``guardian.commands`` entry points.

A consumer declares each command in its ``pyproject.toml``::

    [project.entry-points."guardian.commands"]
    env = "learning.commands:env"

where ``learning.commands`` is a light module (standard library and this module only) holding a
:class:`Command`: the one-line help ``guardian --help`` prints, and the ``"module:function"`` that
adds the full subparser. That function's module (which may import torch) is imported only when
the command itself is called, so ``guardian --help`` costs one small import per consumer.

Views that consumers add to ``guardian studio`` are found the same way, through the
``guardian.studio_views`` entry points::

    [project.entry-points."guardian.studio_views"]
    guardian_map = "learning.studio_view"

each naming a light handler (a module or object: a ``title`` and the functions ``applies``,
``scene`` and ``detail`` that engine/studio/views.py describes). Only the studio loads them,
when it lists its views, so a handler imports its heavy packages inside those functions.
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


def discover(reserved: frozenset[str] = frozenset()) -> dict[str, Command]:
    """The registered commands by name, skipping (with a warning) names the engine uses itself
    and entry points that do not name a :class:`Command`."""
    return _discover(GROUP, lambda loaded: isinstance(loaded, Command), "command", "an engine.plugins.Command",
                     reserved)


VIEW_FUNCTIONS = ("applies", "scene", "detail")


def is_view(handler: object) -> bool:
    """Does ``handler`` have what a studio view needs (a title and its three functions)?"""
    return isinstance(getattr(handler, "title", None), str) and all(
        callable(getattr(handler, name, None)) for name in VIEW_FUNCTIONS)


def discover_views() -> dict[str, object]:
    """The registered studio views' handlers by name (broken or incomplete ones skipped, with a warning)."""
    return _discover(VIEW_GROUP, is_view, "studio view", "a view (a title and " + "/".join(VIEW_FUNCTIONS) + ")")


def _discover(group: str, accepts: Callable[[object], bool], what: str, wanted: str,
              reserved: frozenset[str] = frozenset()) -> dict:
    """The entry points of ``group`` that load and that ``accepts``, by name; a warning for each other."""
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
        if not accepts(loaded):
            _warn(f"ignoring the plugin {what} {point.name!r}: {point.value} is not {wanted}")
            continue
        found[point.name] = loaded
    return found


def _warn(message: str) -> None:
    print(f"guardian: warning: {message}", file=sys.stderr)
