"""A touchdown through the real sensor models: the impact counts for its true velocity change,
GPS stays accepted, and on the ground (landed per the real land detector) the estimate holds."""
import math

import numpy as np
from ekf_harness import fly

from flightstack.lib.commander.land_detector import LandDetector, LandDetectorInput
from sitl.reference_motion import raised_cosine
from flightstack.lib.rotation import euler_to_quat
from flightstack.topics import GroundTruth, SensorImu, VehicleLandDetected

T_TD = 5.0  # touchdown, s
V_DESCENT = 0.7  # m/s, as the stage 2 landing
Z0 = -V_DESCENT * (T_TD - 2.0 - 0.5)  # descent starts at 2 s, eased in over 1 s
KICK_S, KICK_E = 0.02, 0.15  # the impact also shoves the vehicle east at 0.15 m/s for 20 ms
WEIGHT_N = 40.0
Q = euler_to_quat(0.0, 0.0, 0.3)
_Z4 = np.zeros(4)


class TouchdownMotion:
    """Still at 1.75 m (alignment), a 0.7 m/s descent, a rigid touchdown that stops the vertical
    velocity within one 1 ms step (~70 g, past a 16 g accelerometer's range), then rest.
    a_N is each 1 ms step's mean acceleration, as the plant reports it."""

    duration_s = 15.0

    @staticmethod
    def pv(t):
        if t <= T_TD:
            r, integral, _ = raised_cosine(t, 2.0, 1.0)
            return np.array([0.0, 0.0, Z0 + V_DESCENT * integral]), np.array([0.0, 0.0, V_DESCENT * r])
        kick = min(t - T_TD, KICK_S)
        v_e = KICK_E if t - T_TD <= KICK_S else 0.0
        return np.array([0.0, KICK_E * kick, 0.0]), np.array([0.0, v_e, 0.0])

    def truth(self, t_us):
        t = t_us * 1e-6
        p, v = self.pv(t)
        a = (v - self.pv(t - 1e-3)[1]) / 1e-3
        return GroundTruth(t_us, p, v, Q, np.zeros(3), a, _Z4, _Z4, _Z4, _Z4, np.full(4, WEIGHT_N / 4),
                           np.ones(4), in_contact=t >= T_TD)


def land_detector_feed():
    """The commander's land detector, fed with the estimate (as in the stack) at 50 Hz; the
    thrust drops to idle 0.2 s after touchdown (the controller's job, not the estimator's)."""
    ld = LandDetector()

    def feed(now_us, state):
        if state is None or now_us % 20_000:
            return []
        thrust = WEIGHT_N if now_us < (T_TD + 0.2) * 1e6 else 0.1 * WEIGHT_N
        out = ld.step(now_us, LandDetectorInput(True, state.v_N, state.w_B, thrust, WEIGHT_N, True))
        return [VehicleLandDetected(now_us, landed=out.landed, maybe_landed=out.maybe_landed)]
    return feed


def recorder(seen):
    def keep(samples):
        seen.extend(s for s in samples if type(s) is SensorImu)
        return samples
    return keep


def test_touchdown_spike_keeps_gps_accepted_and_the_estimate_holds_on_the_ground():
    imu = []
    run = fly(TouchdownMotion(), seed=2, tick_us=1000, inputs=land_detector_feed(), corrupt=recorder(imu))
    # the sensor saw the impact as a real IMU does: over its interval, clipped at its range
    clipped = [s for s in imu if s.accel_clipping]
    assert clipped and all(s.accel_clipping & 4 for s in clipped)
    assert all(abs(t * 1e-6 - T_TD) < 0.005 for t in (s.timestamp_sample_us for s in clipped))
    after = run.t > T_TD
    ratio = np.array([s.vel_test_ratio for s in run.status])
    print(f"touchdown: max GPS velocity test ratio {ratio[after].max():.2f}")
    assert ratio[after].max() < 1.0
    assert run.est.counts["gps_vel"] == 0 and run.est.counts["gps_pos"] == 0
    assert run.est.resets == {"gps_pos": 0, "gps_vel": 0}
    # on the ground the estimate stays put within a few cm of the truth
    ground = run.t > T_TD + 0.3
    h_err = np.hypot(run.p_err[ground, 0], run.p_err[ground, 1])
    print(f"on the ground: max horizontal error {h_err.max() * 100:.1f} cm, "
          f"vertical {np.abs(run.p_err[ground, 2]).max() * 100:.1f} cm")
    assert h_err.max() < 0.05
    assert np.abs(run.p_err[ground, 2]).max() < 0.08
    # landed (from the land detector) and still: zero velocity fused at 5 Hz
    assert run.est.rest.at_rest
    flags = run.est.states(int(TouchdownMotion.duration_s * 1e6))
    assert not flags.in_air and flags.at_rest and flags.zvu_count == run.est.rest.zvu_fused
    assert run.est.rest.zvu_fused >= 5 * (TouchdownMotion.duration_s - T_TD - 3.0)
    assert np.linalg.norm(run.v_err[-1]) < 0.02

    # The cause, shown: the same touchdown seen by an IMU that only gets every 4th truth
    # (point samples, as the sensor model used to be) misses the impact; GPS is then refused.
    coarse = fly(TouchdownMotion(), seed=2, tick_us=4000, inputs=land_detector_feed())
    ratio_c = np.array([s.vel_test_ratio for s in coarse.status])
    assert ratio_c[coarse.t > T_TD].max() > 1.0 and coarse.est.counts["gps_vel"] > 0


def test_gps_lost_on_the_ground_the_rest_position_is_held():
    def gps_off(now, suite):
        if now == 8_000_000:
            suite.set_failed("gps", True)

    held = fly(TouchdownMotion(), seed=4, tick_us=1000, inputs=land_detector_feed(), events=gps_off)
    blind = fly(TouchdownMotion(), seed=4, tick_us=1000, events=gps_off)  # no land detector
    late = held.t > 9.5
    moved = np.ptp(held.p_est[late, 0:2], axis=0).max()
    eph_held = held.status[-1].pos_horiz_std_m
    eph_blind = blind.status[-1].pos_horiz_std_m
    print(f"GPS lost on the ground: estimate moved {moved * 100:.2f} cm; horizontal std "
          f"{eph_held:.2f} m held, {eph_blind:.2f} m without the land detector")
    assert moved < 0.03 and held.est.rest.hold_fused > 0
    assert eph_held < 1.0
    # "landed" comes only from the land detector topic: without it nothing is assumed
    assert blind.est.rest.zvu_fused == 0 and blind.est.rest.hold_fused == 0
    assert eph_blind > eph_held
    assert math.isfinite(eph_blind)
