"""Validation of the estimators' tuning dataclasses (``LocalizerParams``, ``BallParams``,
``TrackerParams``).

Every field is a number (or a tuple of numbers) that must be finite and >= 0; some must
be > 0, be integers, lie in [0, 1], or may be infinite. A bad value raises a
``ValueError`` (or ``TypeError`` for a non-number) naming the class, field and value.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

__all__ = ["check_params"]


def check_params(params, positive: tuple[str, ...] = (), integer: tuple[str, ...] = (),
                 unit: tuple[str, ...] = (), infinite_ok: tuple[str, ...] = ()) -> None:
    """Raise if a field of the dataclass instance ``params`` breaks its rule (see module doc)."""
    cls = type(params).__name__
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        for x in value if isinstance(value, tuple) else (value,):
            if isinstance(x, bool) or not isinstance(x, numbers.Real):
                raise TypeError(f"invalid {cls}: {f.name}={value!r} (must be a number)")
            if math.isnan(x) or (math.isinf(x) and f.name not in infinite_ok):
                raise ValueError(f"invalid {cls}: {f.name}={value!r} (must be finite)")
            if f.name in integer and x != int(x):
                raise ValueError(f"invalid {cls}: {f.name}={value!r} (must be an integer)")
            if f.name in positive and not x > 0:
                raise ValueError(f"invalid {cls}: {f.name}={value!r} (must be > 0)")
            if x < 0:
                raise ValueError(f"invalid {cls}: {f.name}={value!r} (must be >= 0)")
            if f.name in unit and x > 1:
                raise ValueError(f"invalid {cls}: {f.name}={value!r} (must lie in [0, 1])")
