"""Thrust -> normalised control and PWM, disarmed / stopped values, clamping."""
import numpy as np

from flightstack.lib.allocation.motor_output import PwmConfig, motor_outputs


def test_linear_mapping_and_clamping():
    out = motor_outputs(np.array([0.0, 15.0, 30.0, 7.5]), 30.0, armed=True)
    np.testing.assert_allclose(out.control, [0.0, 0.5, 1.0, 0.25])
    np.testing.assert_allclose(out.pwm_us, [1000, 1500, 2000, 1250])
    np.testing.assert_allclose(out.T, [0.0, 15.0, 30.0, 7.5])
    # Out-of-range and non-finite demands never leave the range.
    out = motor_outputs(np.array([-5.0, 1e9, np.nan, np.inf]), 30.0, armed=True)
    np.testing.assert_allclose(out.T, [0.0, 30.0, 0.0, 0.0])
    np.testing.assert_allclose(out.control, [0.0, 1.0, 0.0, 0.0])
    assert np.all((out.pwm_us >= 1000) & (out.pwm_us <= 2000))


def test_agile_configuration_scales_to_50_newton():
    out = motor_outputs(np.array([25.0, 50.0, 60.0, 0.0]), 50.0, armed=True)
    np.testing.assert_allclose(out.control, [0.5, 1.0, 1.0, 0.0])
    np.testing.assert_allclose(out.pwm_us, [1500, 2000, 2000, 1000])


def test_disarmed_and_stopped_motors_report_the_disarmed_value():
    out = motor_outputs(np.array([10.0, 10.0, 10.0, 10.0]), 30.0, armed=False)
    assert np.all(np.isnan(out.control))
    np.testing.assert_array_equal(out.pwm_us, 900)
    np.testing.assert_array_equal(out.T, 0.0)  # finite: the land detector sums it
    out = motor_outputs(np.array([10.0, 10.0, 10.0, 10.0]), 30.0, armed=True,
                        stopped=np.array([False, True, False, False]))
    assert np.isnan(out.control[1]) and out.pwm_us[1] == 900 and out.T[1] == 0.0
    np.testing.assert_allclose(out.control[[0, 2, 3]], 1 / 3)
    out = motor_outputs(np.full(4, 10.0), 30.0, armed=False, pwm=PwmConfig(1100, 1900, 950))
    np.testing.assert_array_equal(out.pwm_us, 950)
    out = motor_outputs(np.array([0.0, 30.0, 15.0, 15.0]), 30.0, armed=True, pwm=PwmConfig(1100, 1900, 950))
    np.testing.assert_allclose(out.pwm_us, [1100, 1900, 1500, 1500])
