"""Each core's config has defaults of its own (so a test can build the core without a
parameter store) and a builder from the store in its module (modules/<thing>/config.py).
Two places for one default: these tests keep them equal, and check that every parameter a
builder reads really reaches the config."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flightstack.lib.allocation.mixer import MixerConfig
from flightstack.lib.commander.config import CommanderParams
from flightstack.lib.ekf import EstimatorConfig
from flightstack.lib.envelope.envelope import EnvelopeConfig
from flightstack.lib.failure_detector.failure_detector import FailureDetectorConfig
from flightstack.lib.navigator.config import NavigatorParams
from flightstack.model.m4 import NOMINAL
from flightstack.modules.commander.config import commander_config
from flightstack.modules.envelope.config import envelope_config
from flightstack.modules.estimator.config import estimator_config
from flightstack.modules.failure_detector.config import failure_detector_config
from flightstack.modules.mixer.config import mixer_config
from flightstack.modules.navigator.config import navigator_config
from flightstack.params import INT32, ParamStore

CONFIGS = {  # name: (builder from a store, the core's own defaults)
    "commander": (commander_config, CommanderParams),
    "navigator": (lambda s: navigator_config(s, NOMINAL), NavigatorParams),
    "estimator": (estimator_config, EstimatorConfig),
    "envelope": (lambda s: envelope_config(s, True), EnvelopeConfig),
    "failure_detector": (failure_detector_config, FailureDetectorConfig),
    "mixer": (mixer_config, MixerConfig),
}
# Read by a builder but not meant to move its config at the default of the others:
# M4_CONFIG only matters (navigator) when M4_ACC_LAT_MAX <= 0 chooses the agile bound.
SELECTORS = {"navigator": {"M4_CONFIG"}}


def _differences(a, b, path="") -> list[str]:
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return [d for f in dataclasses.fields(a) for d in _differences(getattr(a, f.name), getattr(b, f.name),
                                                                        f"{path}.{f.name}")]
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return [] if np.array_equal(np.asarray(a, float), np.asarray(b, float)) else [f"{path}: {a} != {b}"]
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


class _Recording(ParamStore):
    def __init__(self, base: ParamStore):
        self.__dict__.update(base.__dict__)
        self.read: list[str] = []

    def get(self, name):
        self.read.append(name)
        return super().get(name)


def _other_value(store: ParamStore, name: str) -> float:
    d = store.declaration(name)
    v = store.get(name)
    if d.type == INT32:
        return v + 1 if v + 1 <= d.max else v - 1
    return v + 0.5 * (d.max - v) if d.max > v else v - 0.5 * (v - d.min)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_core_defaults_are_the_parameter_defaults(name):
    build, cls = CONFIGS[name]
    assert _differences(build(ParamStore.default()), cls()) == []


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_parameter_a_builder_reads_reaches_the_config(name):
    build, _ = CONFIGS[name]
    rec = _Recording(ParamStore.default())
    base = build(rec)
    read = sorted(set(rec.read) - SELECTORS.get(name, set()))
    assert read, "the builder reads no parameter"
    unmoved = []
    for p in read:
        store = ParamStore.default()
        store.set(p, _other_value(store, p), persist=False)
        if not _differences(build(store), base):
            unmoved.append(p)
    assert unmoved == []
