"""FailureDetectorModule: wires IMU, state and motor commands to the FDI core (never an injection)."""
from __future__ import annotations

from flightstack.bus import Bus
from flightstack.lib.failure_detector.attitude_check import AttitudeCheckConfig
from flightstack.lib.failure_detector.effectiveness_estimator import EstimatorConfig
from flightstack.lib.failure_detector.failure_detector import (FailureDetector, FailureDetectorConfig,
                                                               FailureDetectorInputs)
from flightstack.lib.failure_detector.isolation import IsolationConfig
from flightstack.lib.failure_detector.sudden_loss import SuddenLossConfig
from flightstack.model.m4 import M4Model
from flightstack.params import ParamStore
from flightstack.topics import (ActuatorMotors, ArmingState, FailureDetectorStatus, HomePosition, NavigatorStatus,
                                SensorImu, StatusText, VehicleLandDetected, VehicleState, VehicleStatus)

GROUND_CLEARANCE_M = 1.0  # below this height in a landing, contact forces may begin


def failure_detector_config(p: ParamStore) -> FailureDetectorConfig:
    g = p.get
    est = EstimatorConfig(lpf_hz=float(g("M4_FD_LPF")), q_per_sqrt_s=float(g("M4_FD_Q")),
                          sigma_torque_Nm=float(g("M4_FD_SIG_TAU")), sigma_force_N=float(g("M4_FD_SIG_F")),
                          gyro_noise_rad_s=float(g("EKF2_GYR_NOISE")), accel_noise_m_s2=float(g("EKF2_ACC_NOISE")),
                          raw_noise_scale=float(g("M4_FD_RAW_NSE")))
    sudden = SuddenLossConfig(g_min=float(g("M4_FD_SUD_G")), loss_min=float(g("M4_FD_SUD_MIN")))
    iso = IsolationConfig(threshold=float(g("M4_FD_EFF_THR")), trigger_s=float(g("M4_FD_TTRI")),
                          clear_s=float(g("M4_FD_CLR_T")), confidence_k=float(g("M4_FD_FLAG_K")))
    att = AttitudeCheckConfig(float(g("FD_FAIL_R")), float(g("FD_FAIL_P")),
                              float(g("FD_FAIL_R_TTRI")), float(g("FD_FAIL_P_TTRI")))
    return FailureDetectorConfig(est, iso, att, sudden, act_enabled=bool(g("FD_ACT_EN")),
                                 min_thrust_to_weight=float(g("M4_FD_MIN_TW")),
                                 min_judged_thrust_N=float(g("M4_FD_OBS_T")),
                                 sudden_enabled=bool(g("M4_FD_SUD_EN")))


class FailureDetectorModule:
    name = "failure_detector"
    rate_hz = 250.0
    reads = (SensorImu, ActuatorMotors, VehicleStatus, VehicleLandDetected, NavigatorStatus, VehicleState,
             HomePosition)
    writes = (FailureDetectorStatus, StatusText)

    def __init__(self, bus: Bus, params: ParamStore, model: M4Model, **opts):
        self.bus, self.params, self.model = bus, params, model
        self.core = FailureDetector(model, self.rate_hz, failure_detector_config(params), posture=opts.get("posture"))
        self._generation = params.generation
        self._imu = bus.subscribe(SensorImu, maxlen=32)
        self._motors = bus.subscribe(ActuatorMotors, maxlen=32)

    def update_params(self) -> None:
        if self.params.generation != self._generation:
            self._generation = self.params.generation
            self.core.configure(failure_detector_config(self.params))

    def update(self, now_us: int) -> None:
        self.update_params()
        b = self.bus
        vs = b.latest(VehicleStatus)
        ld = b.latest(VehicleLandDetected)
        nav = b.latest(NavigatorStatus)
        st = b.latest(VehicleState)
        home = b.latest(HomePosition)
        # Ground contact forces look like lost thrust: learn only clear of the ground, so
        # not while (maybe) landed nor in the last metre of a landing.
        low = st is None or home is None or home.p_N[2] - st.p_N[2] < GROUND_CLEARANCE_M
        near_ground = (ld is not None and (ld.landed or ld.maybe_landed)) or \
            (nav is not None and nav.landing and low)
        inp = FailureDetectorInputs(
            imu=list(self._imu.drain()), state=st,
            motor_commands=[(m.timestamp_us, m.T) for m in self._motors.drain()],
            armed=vs is not None and vs.arming_state == ArmingState.ARMED,
            landed=bool(near_ground))
        status, texts = self.core.step(now_us, inp)
        b.publish(status)
        for t in texts:
            b.publish(t)
