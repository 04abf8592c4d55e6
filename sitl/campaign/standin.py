"""A CPU-bound stand-in runner with the real plant, for the campaign benchmark and demos
until (or besides) the full scenario runner: `duration_s` (default 1) s of simulated hover of sitl.plant.Plant
at 1 kHz, open-loop hover thrust, one rotor losing `fault.lost_fraction` at
`fault.time_s` (wrapped into the flown second). Passes when the tilt stays below 20 deg.

    m4 campaign FILE --runner sitl.campaign.standin:run_case
"""
from __future__ import annotations

import math

_PLANTS: dict = {}  # one plant per articulation per worker process (URDF loading is slow)


def run_case(overrides: dict, seed: int) -> dict:
    from flightstack.lib.rotation import tilt_rad
    from sitl.plant import Plant

    sim_s = float(overrides.get("duration_s", 1.0))
    art = overrides.get("articulation", "full")
    plant = _PLANTS.get(art)
    if plant is None:
        plant = _PLANTS[art] = Plant(articulation=art)
    hover = plant.model.hover_thrust_N
    plant.reset(p_N=(0.0, 0.0, -5.0), on_ground=False, T_N=[hover] * 4)
    plant.set_motor_thrusts([hover] * 4)
    rotor = int(overrides.get("fault.rotor", 4)) - 1
    fraction = float(overrides.get("fault.lost_fraction", 1.0))
    t_fault = float(overrides.get("fault.time_s", 0.5)) % sim_s
    steps = int(sim_s / plant.dt_s)
    max_tilt = 0.0
    eff = [1.0] * 4
    for k in range(steps):
        if k == int(t_fault / plant.dt_s):
            eff[rotor] = 1.0 - fraction
            plant.set_effectiveness(eff)
        plant.step()
        q = plant.truth().q_NB
        tilt = math.degrees(tilt_rad(q))
        max_tilt = max(max_tilt, tilt)
    return {"passed": max_tilt < 20.0, "max_tilt_deg": max_tilt, "sim_s": sim_s,
            "alt_m": -float(plant.truth().p_N[2])}
