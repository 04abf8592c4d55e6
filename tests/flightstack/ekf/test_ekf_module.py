"""EstimatorModule on the real bus, scheduler and parameter store, fed by the SITL sensors."""
import numpy as np
from ekf_harness import PROJ

from flightstack.bus import Bus
from sitl.reference_motion import HoverMotion, attitude_error_deg
from flightstack.model.m4 import NOMINAL
from flightstack.modules.estimator.module import EstimatorModule
from flightstack.params import ParamStore
from flightstack.scheduler import Scheduler
from flightstack.topics import EstimatorStates, EstimatorStatus, JointEncoders, SensorImu, VehicleState
from sitl.sensors import SensorConfig, SensorSuite


def test_module_wires_sensors_to_vehicle_state_and_status():
    bus, params = Bus(), ParamStore.default()
    assert params.get("EKF2_GPS_P_GATE") == 5.0 and "M4_EKF_EPH_MAX" in params
    module = EstimatorModule(bus, params, NOMINAL)
    assert module.name == "estimator" and module.rate_hz == 250
    sched = Scheduler()
    sched.add(module)
    suite = SensorSuite(SensorConfig(), np.random.default_rng(8), PROJ)
    states, statuses = bus.subscribe(VehicleState, maxlen=4096), bus.subscribe(EstimatorStatus, maxlen=4096)
    imu, enc = bus.subscribe(SensorImu, maxlen=8), bus.subscribe(JointEncoders, maxlen=8)
    est_states = bus.subscribe(EstimatorStates, maxlen=4096)
    motion = HoverMotion()
    errs, n_states, last_imu, last_enc, by_sample = [], 0, None, None, {}
    for now in range(0, 6_000_000, 1000):  # plant ticks at 1 kHz, the module at 250 Hz
        truth = motion.truth(now)
        for s in suite.sample(now, truth):
            bus.publish(s)
        sched.run_until(now)
        for m in imu.drain():
            last_imu = m
        for m in enc.drain():
            last_enc = m
        for st in states.drain():
            n_states += 1
            by_sample[st.timestamp_sample_us] = st
            assert st.timestamp_sample_us == last_imu.timestamp_sample_us
            np.testing.assert_array_equal(st.phi, last_enc.phi)  # joints pass straight through
            np.testing.assert_array_equal(st.psi_rate, last_enc.psi_rate)
            np.testing.assert_allclose(st.w_B, last_imu.gyro_B - bus.latest(EstimatorStatus).gyro_bias_B
                                       if bus.latest(EstimatorStatus) else st.w_B, atol=1e-3)
            if now > 3_000_000:
                errs.append((np.linalg.norm(st.p_N - truth.p_N), attitude_error_deg(st.q_NB, truth.q_NB)))
    st_all = list(statuses.drain())
    assert len(st_all) == 1500  # one status per update, from the first one on
    assert not st_all[0].converged and st_all[-1].converged
    assert n_states == 1250  # one state per IMU sample once aligned at 1 s
    errs = np.array(errs)
    assert errs[:, 0].max() < 0.1 and errs[:, 1].max() < 1.0  # seed 8: a 2.3-sigma accel bias to learn
    last = bus.latest(VehicleState)
    assert last.position_valid and last.attitude_valid and last.velocity_valid

    # estimator_states: 50 Hz once aligned, the filter's states and variances in PX4's slots
    x_all = list(est_states.drain())
    assert len(x_all) == 250
    for x in x_all:
        v = by_sample[x.timestamp_sample_us]
        np.testing.assert_array_equal(x.states[0:10], np.r_[v.q_NB, v.v_N, v.p_N])
    x, ekf = module.core.states(6_000_000), module.core.ekf
    np.testing.assert_array_equal(x.states[10:16], np.r_[bus.latest(EstimatorStatus).gyro_bias_B,
                                                         bus.latest(EstimatorStatus).accel_bias_B])
    P = ekf.P.diagonal()
    np.testing.assert_array_equal(x.covariances[[0, 1, 2, 4, 5, 6, 7, 8, 9]], P[[6, 7, 8, 3, 4, 5, 0, 1, 2]])
    np.testing.assert_array_equal(x.covariances[10:16], P[9:15])
    assert np.isnan(x.states[16:]).all() and np.isnan(x.covariances[[3, *range(16, 24)]]).all()
    assert x.baro_offset_m == ekf.bh and x.baro_offset_var_m2 == P[15] and x.n_states == 16
    # nobody said "landed" (no land detector here): no zero-velocity fusion in the air
    assert x.in_air and not x.at_rest and x.zvu_count == 0

    # parameters reach the filter on the next update
    params.set("M4_EKF_EPH_MAX", 0.1)
    params.set("EKF2_GPS_P_GATE", 3.0)
    sched.run_until(6_000_000)
    assert module.core.cfg.gps_p_gate == 3.0
    assert bus.latest(EstimatorStatus).position_valid  # std ~0.03 m: still inside 0.1 m
    params.set("M4_EKF_EPH_MAX", 0.2)
    assert module.core.cfg.eph_max == 0.1  # ...only once update() has run
    sched.run_until(6_004_000)
    assert module.core.cfg.eph_max == 0.2
