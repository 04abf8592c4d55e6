import numpy as np
import pytest

from flightstack.model.m4 import NOMINAL
from sitl.battery import Battery

H = NOMINAL.hover_thrust_N


def test_hover_current_and_drain():
    b = Battery(capacity_mah=10000, cells=6)
    st = b.step(0, 0.0, np.full(4, H))
    assert 30.0 <= st.current_a <= 40.0
    for k in range(600):
        st = b.step(k * 100_000, 0.1, np.full(4, H))
    assert st.discharged_mah == pytest.approx(st.current_a * 60 / 3.6, rel=1e-9)
    assert st.remaining == pytest.approx(1 - st.discharged_mah / 10000, rel=1e-12)
    assert st.cell_count == 6


def test_voltage_falls_with_charge_and_load():
    full, low = Battery(initial_remaining=1.0), Battery(initial_remaining=0.1)
    idle = full.step(0, 0.0, np.zeros(4)).voltage_v
    assert idle == pytest.approx(6 * 4.2, abs=0.05)
    loaded = full.step(0, 0.0, np.full(4, 30.0)).voltage_v
    assert idle - loaded > 1.0  # IR drop at ~100 A
    assert low.step(0, 0.0, np.zeros(4)).voltage_v < idle - 3.0
    assert Battery.current_a([np.nan, np.nan, np.nan, np.nan]) == pytest.approx(0.5)


def test_empty_battery_stays_at_zero_and_bad_config_refused():
    b = Battery(capacity_mah=10, initial_remaining=0.01)
    st = b.step(0, 10.0, np.full(4, H))
    assert st.remaining == 0.0
    with pytest.raises(ValueError):
        Battery(capacity_mah=-1)
