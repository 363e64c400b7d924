"""Every learning module imports cleanly (no side effects, no missing modules)."""

import importlib
import pkgutil

import learning


def test_import_every_module():
    names = [m.name for m in pkgutil.iter_modules(learning.__path__, "learning.")]
    assert {"learning.world", "learning.env", "learning.masks", "learning.facts"} <= set(names)
    for name in names:
        importlib.import_module(name)
    for name in learning.__all__:
        assert hasattr(learning, name)
