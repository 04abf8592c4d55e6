"""The flight stack: every module on one bus and one scheduler, in data order.

Runs identically against SITL or (one day) hardware: whoever owns the clock publishes the
sensor topics on `bus` and calls `scheduler.run_until(now_us)`.
"""
from __future__ import annotations

from flightstack.bus import Bus
from flightstack.lib.allocation.posture import PostureTerms
from flightstack.model.m4 import AGILE, FAULT_TOLERANT, NOMINAL, M4Model
from flightstack.params import ParamStore
from flightstack.scheduler import Scheduler

ARTICULATIONS = ("sagittal", "full")
CONFIGURATIONS = ("fault_tolerant", "agile")


def model_for(params: ParamStore, base: M4Model = NOMINAL) -> M4Model:
    """The model with the thrust envelope of the configured NMPC set (M4_CONFIG)."""
    return base.with_limits(AGILE if params.get("M4_CONFIG") == 1 else FAULT_TOLERANT)


def articulation_of(params: ParamStore) -> str:
    return ARTICULATIONS[int(params.get("M4_ARTICULATION"))]


def module_classes(truth_state: bool = False) -> list[type]:
    """The flight-stack modules in data (run) order; truth_state leaves the estimator out."""
    # Imported here so a missing optional dependency names the module that needs it.
    from flightstack.modules.commander.module import CommanderModule
    from flightstack.modules.envelope.module import EnvelopeModule
    from flightstack.modules.estimator.module import EstimatorModule
    from flightstack.modules.failure_detector.module import FailureDetectorModule
    from flightstack.modules.mixer.module import MixerModule
    from flightstack.modules.navigator.module import NavigatorModule
    from flightstack.modules.nmpc.module import NmpcModule

    first = [] if truth_state else [EstimatorModule]
    return first + [FailureDetectorModule, EnvelopeModule, CommanderModule, NavigatorModule, NmpcModule, MixerModule]


class FlightStack:
    """Builds the modules; each is also an attribute named after it (stack.mixer ...).
    `truth_state=True` leaves the estimator out: the SITL then publishes VehicleState from
    ground truth (to measure what estimation costs)."""

    def __init__(self, bus: Bus, params: ParamStore, model: M4Model | None = None,
                 truth_state: bool = False, storage_dir: str | None = None, profile: bool = False):
        self.bus = bus
        self.params = params
        self.model = model or model_for(params)
        self.scheduler = Scheduler(profile=profile)
        art = articulation_of(params)
        # Mass properties and B about the centre of mass, once per posture, for every module.
        self.posture = PostureTerms(self.model)
        opts = {"navigator": {"storage_dir": storage_dir}, "nmpc": {"articulation": art}, "envelope": {"articulation": art},
                "mixer": {"posture": self.posture}, "failure_detector": {"posture": self.posture}}
        for cls in module_classes(truth_state):
            setattr(self, cls.name, self.scheduler.add(cls(bus, params, self.model, **opts.get(cls.name, {}))))
