"""The commander's parameters as its core reads them (defaults = the parameters' defaults;
modules/commander/config.py builds them from the parameter store)."""
from __future__ import annotations

from dataclasses import dataclass

from flightstack.lib.commander.failsafe import FailsafeParams
from flightstack.lib.commander.land_detector import LandDetectorParams
from flightstack.lib.commander.preflight import PreflightParams


@dataclass(frozen=True)
class CommanderParams:
    failsafe: FailsafeParams = FailsafeParams()
    preflight: PreflightParams = PreflightParams()
    land: LandDetectorParams = LandDetectorParams()
    com_dl_loss_t: float = 10.0
    sim_speed: float = 1.0  # asked simulated seconds per wall second (0: as fast as possible)
    com_of_loss_t: float = 1.0
    com_rc_loss_t: float = 0.5
    com_disarm_land: float = 2.0
    com_disarm_prflt: float = 10.0
    com_lkdown_tko: float = 3.0
    bat_low_thr: float = 0.15
    bat_crit_thr: float = 0.07
    bat_emergen_thr: float = 0.05
    gf_max_hor_dist: float = 0.0
    gf_max_ver_dist: float = 0.0
    sys_failure_en: int = 0
    fail_slow_loss: float = 0.5
