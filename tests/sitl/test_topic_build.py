"""The fast frozen-dataclass builder used on the 1 kHz SITL path builds ordinary instances."""
import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from flightstack.topics import GroundTruth, SensorImu
from sitl.topic_build import frozen_builder


def test_builds_the_same_instance_as_the_constructor():
    values = (7, np.arange(3.0), np.arange(3.0) + 1, np.array([1.0, 0, 0, 0]), np.zeros(3), np.ones(3),
              np.zeros(4), np.ones(4), np.zeros(4), np.ones(4), np.full(4, 2.0), np.ones(4), True)
    built = frozen_builder(GroundTruth)(values)
    ref = GroundTruth(*values)
    assert type(built) is GroundTruth
    for f in dataclasses.fields(GroundTruth):
        assert getattr(built, f.name) is getattr(ref, f.name)
    assert repr(built) == repr(ref)
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.timestamp_us = 8
    moved = dataclasses.replace(built, timestamp_us=9)
    assert moved.timestamp_us == 9 and moved.p_N is built.p_N


def test_wrong_count_and_unsuitable_classes_are_refused():
    with pytest.raises(TypeError, match="takes 5 values"):
        frozen_builder(SensorImu)((1, 2, np.zeros(3), np.zeros(3)))

    @dataclass
    class Mutable:
        x: int

    @dataclass(frozen=True)
    class Checked:
        x: int

        def __post_init__(self):
            if self.x < 0:
                raise ValueError("x < 0")

    for cls in (Mutable, Checked, int):
        with pytest.raises(TypeError):
            frozen_builder(cls)
