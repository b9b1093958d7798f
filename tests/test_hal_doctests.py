"""The examples in hal's docstrings run and print what they claim."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["hal.errors", "hal.codecs", "hal.bus", "hal.busload", "hal.faults", "hal.devices.hardware_interface",
           "hal.schema", "hal.canfd"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
