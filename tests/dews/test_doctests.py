"""The examples in DEWS's docstrings run."""

import doctest
import importlib

import pytest

MODULES = ["dews.config", "dews.data", "dews.models", "dews.fusion"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
