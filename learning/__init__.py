"""GUARDIAN: the multi-agent city-defence environment with norm-derived action masks.

The names below are imported on first use (PEP 562), so that a light submodule such as
``learning.commands`` (what ``guardian --help`` reads) does not pull in PettingZoo and torch.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

from engine import lazy_exports

if TYPE_CHECKING:
    from .env import SingleDroneEnv, env, parallel_env, raw_env
    from .facts import state_facts
    from .masks import Catalogue, NormMasks
    from .world import Action, World, WorldConfig

_LAZY = {
    "SingleDroneEnv": ".env", "env": ".env", "parallel_env": ".env", "raw_env": ".env",
    "state_facts": ".facts",
    "Catalogue": ".masks", "NormMasks": ".masks",
    "Action": ".world", "World": ".world", "WorldConfig": ".world",
}

__all__ = ["Action", "Catalogue", "NormMasks", "SingleDroneEnv", "World", "WorldConfig", "env",
           "parallel_env", "raw_env", "state_facts"]


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


class _Package(types.ModuleType):
    """Keeps ``learning.env`` the environment factory (PettingZoo's ``env()``): importing the
    submodule ``learning.env`` binds the module to the package attribute of the same name, which
    the eager ``from .env import env`` used to overwrite."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "env" and isinstance(value, types.ModuleType):
            value = value.env
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
