"""One SITL simulation: plant + sensors + battery + flight stack in lockstep, optionally
serving MAVLink and writing logs. Everything a scenario, `m4 fly`, `m4 sitl` and replay
share is here, so they fly the same way.

Determinism: one seed feeds one numpy Generator; the plant, sensors and stack get child
generators spawned from it in a fixed order.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from flightstack.bus import Bus
from flightstack.lib.geo import LocalProjection
from flightstack.params import ParamStore
from flightstack.stack import ARTICULATIONS, CONFIGURATIONS, FlightStack, model_for
from flightstack.topics import Mission, MissionItem, VehicleCommand

# Commands the harness sends as if from a ground station on the bus.
HARNESS_SYSID, HARNESS_COMPID = 255, 0


@dataclass
class SimOptions:
    articulation: str = "full"
    config: str = "fault_tolerant"
    seed: int = 0
    truth_state: bool = False
    noise_scale: float = 1.0
    wind_N: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0  # Dryden turbulence, horizontal intensity
    # Plant aerodynamics (sitl.aero: body and rotor drag, turbulence, ground effect). On by
    # default: the stack flies in air, and predicts the drag it can know (docs/aerodynamics.md).
    aero: bool = True
    # With aero: each rotor's maximum thrust follows the pack voltage (rated at full charge).
    # Off by default: the sagging pack takes most of the 5 % thrust margin a complete loss at
    # 30 N leaves, and those flights miss their criteria (docs/aerodynamics.md).
    battery_thrust_limit: bool = False
    # Isotropic drag on the base, N/(m/s)^2, without aero; None: a small default when there is
    # wind (wind acts through it), none otherwise.
    drag_coeff: float | None = None
    params: dict[str, float] = field(default_factory=dict)
    param_file: str | None = None
    storage_dir: str | None = None
    speed: float = 0.0
    profile: bool = False
    journal_path: str | None = None  # inputs.jsonl: the inbound stream, for m4 replay

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def plant_matched_params(opts: SimOptions) -> dict[str, int]:
    """The stack's model of the air set to the simulated plant's, as a SITL airframe's
    parameters match its simulated vehicle (configuration, not a measurement): a plant without
    aerodynamics has no drag to predict and no battery limit to plan for. Explicit params win."""
    if not opts.aero:
        return {"M4_FD_DRAG_EN": 0, "M4_NMPC_DRAG": 0, "M4_BAT_THR_EN": 0}
    return {} if opts.battery_thrust_limit else {"M4_BAT_THR_EN": 0}


class Simulation:
    def __init__(self, opts: SimOptions, edge: Callable[[int], None] | None = None):
        from sitl.battery import Battery
        from sitl.lockstep import LockstepRunner
        from sitl.plant import Plant
        from sitl.sensors import SensorConfig, SensorSuite

        if opts.articulation not in ARTICULATIONS:
            raise ValueError(f"articulation {opts.articulation!r} is not one of {ARTICULATIONS}")
        if opts.config not in CONFIGURATIONS:
            raise ValueError(f"config {opts.config!r} is not one of {CONFIGURATIONS}")
        self.opts = opts
        self.params = ParamStore.default(path=opts.param_file)
        self.params.set_many({"M4_ARTICULATION": ARTICULATIONS.index(opts.articulation),
                              "M4_CONFIG": CONFIGURATIONS.index(opts.config),
                              "SIM_SPEED": opts.speed, **plant_matched_params(opts), **opts.params})
        # What replay must start from: every value that differs from its default.
        self.start_params = self.params.non_default()
        self.bus = Bus()
        self.model = model_for(self.params)
        self.projection = LocalProjection()
        rng = np.random.default_rng(opts.seed)
        # spawn(3)'s first two children are spawn(2)'s: adding the air's kept older flights.
        sensor_rng, self.harness_rng, air_rng = rng.spawn(3)
        drag = opts.drag_coeff
        if drag is None:
            drag = 0.02 if any(opts.wind_N) and not opts.aero else 0.0
        self.plant = Plant(self.model, articulation=opts.articulation, drag_coeff=drag,
                           wind_N=np.asarray(opts.wind_N, dtype=float))
        self.plant.reset(p_N=(0.0, 0.0, 0.0), on_ground=True)
        self.sensors = SensorSuite(SensorConfig(scale=opts.noise_scale), rng=sensor_rng,
                                   projection=self.projection)
        self.battery = Battery()
        if opts.aero:
            from sitl.aero import Aerodynamics
            self.plant.aero = Aerodynamics(self.model, wind_N=opts.wind_N, gust_std_m_s=opts.gust_std_m_s,
                                           rng=air_rng, dt_s=self.plant.dt_s,
                                           battery=self.battery if opts.battery_thrust_limit else None)
        elif opts.gust_std_m_s > 0:
            raise ValueError("wind.gust_std_m_s needs the plant aerodynamics (aero = true)")
        self.stack = FlightStack(self.bus, self.params, self.model, truth_state=opts.truth_state,
                                 storage_dir=opts.storage_dir, profile=opts.profile)
        self.runner = LockstepRunner(self.plant, self.sensors, self.battery, self.bus,
                                     self.stack.scheduler, speed=opts.speed, edge=edge,
                                     truth_state=opts.truth_state)
        self._fence: tuple[MissionItem, ...] = ()  # the harness's last accepted FENCE plan
        self.journal = None
        if opts.journal_path:
            from sitl.journal import InputJournal
            self._journal_file = open(opts.journal_path, "w")
            self.journal = InputJournal(self._journal_file)
            self.bus.taps.append(self.journal)
            self.params.observers.append(lambda n, v: self.journal.param_changed(self.now_us, n, v))

    # ---- time ---------------------------------------------------------------------------
    @property
    def now_us(self) -> int:
        return self.plant.time_us

    def run_for(self, seconds: float) -> None:
        self.runner.run(seconds)

    def run_until(self, pred: Callable[[], bool], timeout_s: float, check_every_s: float = 0.02) -> bool:
        """Advance until pred() holds (checked every check_every_s of sim time)."""
        end = self.now_us + int(timeout_s * 1e6)
        while self.now_us < end:
            if pred():
                return True
            self.runner.run(check_every_s)
        return pred()

    # ---- inputs, as a ground station would give them -----------------------------------
    def command(self, command: int, *params: float, **named: float) -> None:
        p = list(params) + [float("nan")] * (7 - len(params))
        kw = {f"param{i + 1}": v for i, v in enumerate(p)}
        kw.update(named)
        self.bus.publish(VehicleCommand(timestamp_us=self.now_us, command=command,
                                        source_system=HARNESS_SYSID, source_component=HARNESS_COMPID,
                                        **kw))

    def upload(self, items: tuple[MissionItem, ...], mission_type: int = 0) -> None:
        """Validate and publish a plan exactly as the MAVLink upload does (same validation
        against the stored fence, same plan id)."""
        from flightstack.lib.navigator.mission_store import mission_crc
        from flightstack.lib.navigator.validation import validate_mission
        from flightstack.topics import HomePosition, MissionType

        result, msg = validate_mission(items, mission_type, self.params, self.bus.latest(HomePosition),
                                       fence=self._fence)
        if result != 0:
            raise ValueError(f"mission refused: {msg}")
        if mission_type == MissionType.FENCE:
            self._fence = tuple(items)
        self.bus.publish(Mission(timestamp_us=self.now_us, mission_type=mission_type,
                                 items=tuple(items), mission_id=mission_crc(items)))

    def close(self) -> None:
        if self.journal is not None:
            self._journal_file.close()
            self.journal = None
        self.plant.close()
