"""Fast construction of frozen topic dataclasses on the 1 kHz SITL path.

A frozen dataclass's generated __init__ sets every field through object.__setattr__
(~0.25 us per field); GroundTruth has 13 fields and is built every plant step. The builder
fills the instance's __dict__ in one go instead. The result is an ordinary instance (same
fields, equality, repr, dataclasses.replace); only classes whose __init__ does nothing but
store its arguments qualify, which the builder checks once.
"""
from __future__ import annotations

import dataclasses
from typing import Callable


def frozen_builder(cls) -> Callable[[tuple], object]:
    """A function values -> cls instance, values = every field in declaration order."""
    if not dataclasses.is_dataclass(cls) or not cls.__dataclass_params__.frozen:
        raise TypeError(f"{cls.__name__} is not a frozen dataclass")
    if hasattr(cls, "__post_init__") or "__slots__" in cls.__dict__:
        raise TypeError(f"{cls.__name__} has __post_init__ or __slots__: use its constructor")
    fields = dataclasses.fields(cls)
    if any(not f.init for f in fields):
        raise TypeError(f"{cls.__name__} has init=False fields: use its constructor")
    names = tuple(f.name for f in fields)
    n = len(names)
    new = object.__new__

    def build(values):
        if len(values) != n:
            raise TypeError(f"{cls.__name__} takes {n} values, got {len(values)}")
        obj = new(cls)
        obj.__dict__.update(zip(names, values))
        return obj

    return build
