"""A simple Li-ion pack: current from rotor thrust (momentum theory, I ~ T^1.5), voltage from
a per-cell open-circuit curve minus the internal-resistance drop. At the M4's hover
(4 x 14.7 N) it draws ~35 A, so a 10 Ah pack hovers for ~17 min."""
from __future__ import annotations

import numpy as np

from flightstack.topics import BatteryStatus

# Per-cell open-circuit voltage against state of charge (typical LiPo discharge curve).
OCV_SOC = (0.0, 0.05, 0.10, 0.20, 0.40, 0.60, 0.80, 0.90, 1.00)
OCV_V = (3.27, 3.50, 3.61, 3.69, 3.76, 3.84, 3.97, 4.06, 4.20)
CURRENT_PER_T15 = 0.155  # A per N^1.5 per rotor: 8.7 A per rotor at 14.7 N
IDLE_CURRENT_A = 0.5  # avionics, computer
CELL_RESISTANCE_OHM = 0.004


class Battery:
    def __init__(self, capacity_mah: float = 10000.0, cells: int = 6, initial_remaining: float = 1.0):
        if capacity_mah <= 0 or cells <= 0 or not 0.0 <= initial_remaining <= 1.0:
            raise ValueError("battery needs capacity_mah > 0, cells > 0, initial_remaining in [0, 1]")
        self.capacity_mah = float(capacity_mah)
        self.cells = int(cells)
        self.initial_remaining = float(initial_remaining)
        self.discharged_mah = 0.0

    @property
    def remaining(self) -> float:
        return max(0.0, self.initial_remaining - self.discharged_mah / self.capacity_mah)

    @staticmethod
    def current_a(T: np.ndarray) -> float:
        T = np.nan_to_num(np.asarray(T, dtype=float), nan=0.0).clip(min=0.0)
        return IDLE_CURRENT_A + CURRENT_PER_T15 * float(np.sum(T ** 1.5))

    def open_circuit_v(self) -> float:
        return self.cells * float(np.interp(self.remaining, OCV_SOC, OCV_V))

    def terminal_v(self, current_a: float, remaining: float | None = None) -> float:
        """Pack voltage under load: open-circuit (at `remaining`, default the pack's) minus
        the internal-resistance drop."""
        soc = self.remaining if remaining is None else remaining
        return self.cells * (float(np.interp(soc, OCV_SOC, OCV_V)) - current_a * CELL_RESISTANCE_OHM)

    def step(self, now_us: int, dt_s: float, T: np.ndarray) -> BatteryStatus:
        """Drain for dt_s at the current drawn by thrusts T and report the pack's state."""
        current = self.current_a(T)
        self.discharged_mah += current * dt_s / 3.6
        voltage = self.terminal_v(current)
        return BatteryStatus(timestamp_us=now_us, voltage_v=voltage, current_a=current,
                             remaining=self.remaining, discharged_mah=self.discharged_mah,
                             cell_count=self.cells)
