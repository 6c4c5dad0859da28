"""NaN never leaves as a result (issue 26, item 6): :func:`cdpr_model.errors.reject_nan`, which
model_node applies to every margin before it answers SUCCESS or publishes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cdpr_model.errors import CdprError, NumericalError, reject_nan


def test_reject_nan():
    reject_nan("margin 'capacity'", [0.1, -0.2, math.inf, -math.inf])       # inf is a value, not a failure
    reject_nan("empty", np.zeros(0))
    with pytest.raises(NumericalError) as err:
        reject_nan("margin 'capacity'", np.array([0.5, np.nan, np.nan]))
    assert isinstance(err.value, CdprError) and err.value.code == "NUMERICAL_ERROR"
    assert "margin 'capacity' is NaN at 2 of 3 entries" in str(err.value)
