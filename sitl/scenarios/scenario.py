"""What a scenario is, as plain frozen dataclasses; sitl/scenarios/schema.py reads and writes
them from TOML files."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Fault:
    time_s: float | None = None  # scenario time; None with at_waypoint set
    at_waypoint: int | None = None  # 1-based waypoint index that triggers it on arrival
    rotor: int = 4  # 1-based
    lost_fraction: float = 1.0  # 0..1 loss of effectiveness
    time_window_s: tuple[float, float] | None = None  # uniform random time (seeded)
    progressive: bool = False  # the loss grows to lost_fraction in thirds, PROGRESSIVE_STEP_S apart


PROGRESSIVE_STEP_S = 2.0  # the thesis's stage 2 schedule: 33 / 66 / 100 % two seconds apart


@dataclass(frozen=True)
class Turn:
    angle_deg: float = 90.0
    speed_m_s: float = 14.5
    entry_m: float = 60.0  # straight leg before the corner
    exit_m: float = 50.0
    # Acceptance radius of the corner waypoint: the navigator rounds the corner with an arc
    # passing 0.4 of it from the vertex, which sets the corner speed sqrt(a_lat * r).
    acceptance_m: float = 1.0


@dataclass(frozen=True)
class Waypoints:
    points_N: tuple[tuple[float, float, float], ...] = ()  # local NED from home, m
    hold_s: float = 1.0
    speed_m_s: float = 3.0
    acceptance_m: float = 0.3
    land: bool = True  # land at the last point


@dataclass(frozen=True)
class Criteria:
    """Pass criteria; None = not checked."""

    max_tilt_after_fault_deg: float | None = None
    max_pos_err_m: float | None = None  # hover: distance from the hold point after faults
    max_alt_err_m: float | None = None
    yaw_rate_recover_dps: float | None = None  # |yaw rate| below this ...
    yaw_rate_recover_within_s: float | None = None  # ... within this time of complete loss
    waypoint_tol_m: float | None = None
    land_tol_m: float | None = None
    max_cross_track_m: float | None = None
    min_speed_in_turn_m_s: float | None = None
    max_yaw_err_deg: float | None = None
    max_body_rate_dps: float | None = None  # |body rate| after the first fault (whole flight if none)
    max_hpos_err_m: float | None = None  # hover: horizontal distance from the hold point after faults
    max_touchdown_speed_m_s: float | None = None  # speed at the first ground contact
    no_crash: bool = True
    no_false_alarm: bool = True  # no rotor flagged failed before the plant lost any of it


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str = ""
    articulation: str = "full"
    config: str = "fault_tolerant"
    kind: str = "hover"  # hover | waypoints | mission | turn
    duration_s: float = 10.0
    seed: int = 1
    takeoff_alt_m: float = 5.0
    truth_state: bool = False
    aero: bool = True  # plant aerodynamics (drag, turbulence, ground effect)
    battery_limit: bool = False  # with aero: the rotors' maximum thrust follows the battery
    sensor_noise_scale: float = 1.0
    wind_N: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    mission_file: str | None = None
    waypoints: Waypoints = field(default_factory=Waypoints)
    turn: Turn = field(default_factory=Turn)
    faults: tuple[Fault, ...] = ()
    params: dict[str, float] = field(default_factory=dict)
    criteria: Criteria = field(default_factory=Criteria)
    source: str = "<inline>"
