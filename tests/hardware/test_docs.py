"""The Examples of the hardware and emulator modules run as doctests."""

from __future__ import annotations

import doctest

import pytest

from softservo.emulator import protocol2
from softservo.hardware import markers, safety, serial_bridge


@pytest.mark.parametrize("module", [protocol2, markers, safety, serial_bridge])
def test_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
