"""Commander, navigator and external commands: modes, arming, commands and their answers,
home, landing, manual and offboard input, battery, the ground station's heartbeat, and what
the commander and navigator tell each other."""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from flightstack.topics._fields import _z


class NavState(IntEnum):
    """PX4 vehicle_status.nav_state values we use."""

    MANUAL = 0
    POSCTL = 2
    AUTO_MISSION = 3
    AUTO_LOITER = 4
    AUTO_RTL = 5
    OFFBOARD = 14
    AUTO_TAKEOFF = 17
    AUTO_LAND = 18


class ArmingState(IntEnum):
    DISARMED = 1
    ARMED = 2


class FailsafeAction(IntEnum):
    """Ordered by severity: the most severe active one wins."""

    NONE = 0
    WARN = 1
    HOLD = 2
    RTL = 3
    LAND = 4
    DISARM = 5
    TERMINATE = 6


@dataclass(frozen=True)
class VehicleStatus:
    timestamp_us: int
    nav_state: NavState = NavState.AUTO_LOITER
    arming_state: ArmingState = ArmingState.DISARMED
    failsafe: bool = False
    failsafe_action: FailsafeAction = FailsafeAction.NONE
    prearm_ok: bool = False
    armed_time_us: int = 0
    takeoff_time_us: int = 0


@dataclass(frozen=True)
class VehicleCommand:
    """A command from outside (MAVLink COMMAND_LONG/INT, CLI, scenario) or from inside."""

    timestamp_us: int
    command: int
    param1: float = float("nan")
    param2: float = float("nan")
    param3: float = float("nan")
    param4: float = float("nan")
    param5: float = float("nan")  # lat (deg) for INT frames after conversion, or x
    param6: float = float("nan")
    param7: float = float("nan")
    source_system: int = 0
    source_component: int = 0
    confirmation: int = 0
    frame: int = 0  # MAV_FRAME for COMMAND_INT


@dataclass(frozen=True)
class VehicleCommandAck:
    timestamp_us: int
    command: int
    result: int  # MAV_RESULT
    target_system: int = 0
    target_component: int = 0
    result_param2: int = 0


@dataclass(frozen=True)
class StatusText:
    timestamp_us: int
    text: str
    severity: int = 6  # MAV_SEVERITY: 0 emergency .. 6 info, 4 warning, 3 error, 2 critical


@dataclass(frozen=True)
class HomePosition:
    timestamp_us: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    p_N: np.ndarray = _z(3)
    valid: bool = True


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class VehicleLandDetected:
    timestamp_us: int
    landed: bool = True
    maybe_landed: bool = True
    landed_state: LandedState = LandedState.ON_GROUND


@dataclass(frozen=True)
class MissionResult:
    """Navigator progress for MISSION_CURRENT / MISSION_ITEM_REACHED."""

    timestamp_us: int
    seq_current: int = 0
    seq_total: int = 0
    seq_reached: int = -1
    mission_state: int = 1  # MISSION_STATE: 1 no mission, 2 not started, 3 active, 4 paused, 5 complete
    finished: bool = False
    mission_id: int = 0


@dataclass(frozen=True)
class ManualControl:
    """MANUAL_CONTROL scaled to [-1, 1] (z: 0..1 throttle, 0.5 = hold)."""

    timestamp_us: int
    x: float = 0.0
    y: float = 0.0
    z: float = 0.5
    r: float = 0.0


@dataclass(frozen=True)
class OffboardSetpoint:
    """SET_POSITION_TARGET_LOCAL_NED: NaN fields are ignored (type_mask)."""

    timestamp_us: int
    p_N: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    v_N: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    yaw_rad: float = float("nan")
    yaw_rate_rad_s: float = float("nan")  # used when finite (MAVSDK set_velocity_body)


@dataclass(frozen=True)
class BatteryStatus:
    timestamp_us: int
    voltage_v: float
    current_a: float
    remaining: float  # 0..1
    discharged_mah: float = 0.0
    cell_count: int = 6


@dataclass(frozen=True)
class GcsHeartbeat:
    """Seen a ground station's HEARTBEAT (data-link liveness for NAV_DLL_ACT)."""

    timestamp_us: int
    system_id: int = 255
    component_id: int = 190


class SetpointType(IntEnum):
    """PX4 position_setpoint.type: what the navigator is doing right now."""

    POSITION = 0
    VELOCITY = 1
    LOITER = 2
    TAKEOFF = 3
    LAND = 4
    IDLE = 5


@dataclass(frozen=True)
class NavigatorCommand:
    """A VehicleCommand the commander accepted whose parameters the navigator carries out
    (takeoff altitude, reposition target, speed change, mission current). Same fields as
    VehicleCommand; only the commander publishes it, after answering the command."""

    timestamp_us: int
    command: int
    param1: float = float("nan")
    param2: float = float("nan")
    param3: float = float("nan")
    param4: float = float("nan")
    param5: float = float("nan")
    param6: float = float("nan")
    param7: float = float("nan")
    frame: int = 0


@dataclass(frozen=True)
class NavigatorStatus:
    """Navigator -> commander: what it can fly and how far it got."""

    timestamp_us: int
    nav_state: int = 4  # the NavState the navigator is executing
    setpoint_type: SetpointType = SetpointType.IDLE
    mission_valid: bool = False  # a stored, non-empty MISSION it can fly
    takeoff_done: bool = False  # AUTO.TAKEOFF reached its altitude (commander -> AUTO.LOITER)
    landing: bool = False  # descending to land (LAND, RTL final, mission land item)
