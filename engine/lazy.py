"""Public names imported on first use (PEP 562), so that importing a package stays cheap.

``guardian --help`` imports ``engine`` and each consumer's light ``commands`` module; the
packages' ``__init__`` use this so that those imports do not pull in clingo, torch or pandas.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any, Callable, Mapping


def lazy_exports(package: str, table: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package``, whose public name N is imported
    from module ``table[N]`` (absolute, or relative to the package) the first time it is read."""

    def __getattr__(name: str) -> Any:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)  # later reads skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(table))

    return __getattr__, __dir__
