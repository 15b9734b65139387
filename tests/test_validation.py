"""The shared checks and conversions (ffadapt.validation)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ffadapt.exceptions import StateError
from ffadapt.validation import check_vector, finite_or_null


def test_finite_or_null_makes_strict_json() -> None:
    data = {
        "nan": math.nan,
        "inf": [1.0, -math.inf, (np.float64(np.inf), np.float32(2.5))],
        "numpy": {"i": np.int64(3), "b": np.bool_(True), "f": np.float64(0.25)},
        "text": "kept",
        "none": None,
    }
    out = finite_or_null(data)
    assert out == {
        "nan": None,
        "inf": [1.0, None, [None, 2.5]],
        "numpy": {"i": 3, "b": True, "f": 0.25},
        "text": "kept",
        "none": None,
    }
    assert type(out["numpy"]["i"]) is int and type(out["numpy"]["b"]) is bool
    json.dumps(out, allow_nan=False)  # no numpy type and no NaN left


def test_check_vector() -> None:
    a = check_vector([1, 2, 3], 3, "x")
    assert a.dtype == float and a.shape == (3,)
    with pytest.raises(StateError, match=r"^x: shape \(2,\) but expected \(3,\)$"):
        check_vector([1.0, 2.0], 3, "x")
    with pytest.raises(StateError, match=r"^q: non-finite entry$") as e:
        check_vector([0.0, math.nan], 2, "q")
    assert e.value.name == "q"
