"""GUARDIAN: the multi-agent city-defence environment with norm-derived action masks."""

from .env import SingleDroneEnv, env, parallel_env, raw_env
from .facts import state_facts
from .masks import Catalogue, NormMasks
from .world import Action, World, WorldConfig

__all__ = ["Action", "Catalogue", "NormMasks", "SingleDroneEnv", "World", "WorldConfig", "env",
           "parallel_env", "raw_env", "state_facts"]
