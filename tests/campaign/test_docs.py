"""The Examples sections of the sweep's modules (and the overrides they use) run as doctests."""

import doctest

import pytest

from softservo.cli.campaign import spec, store
from softservo.experiments import plant_factory


@pytest.mark.parametrize("module", [spec, store, plant_factory])
def test_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
