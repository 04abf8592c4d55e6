"""What a scenario flies, read from a mission file: positions as the navigator reads them."""
import json

import numpy as np
import pytest

from flightstack.lib.geo import LocalProjection
from sitl.scenarios.plan import build_plan
from sitl.scenarios.schema import parse

PROJ = LocalProjection()  # PX4 SITL home, where the scenarios fly


def _plan_file(tmp_path, items):
    """A QGroundControl .plan with SimpleItems (command, frame, lat, lon, alt); positions are
    stored to 1e-7 deg (about 1 cm), hence the 1 cm tolerance below."""
    body = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2,
                        "plannedHomePosition": [PROJ.ref_lat_deg, PROJ.ref_lon_deg, PROJ.ref_alt_m],
                        "items": [{"type": "SimpleItem", "command": c, "frame": f, "autoContinue": True,
                                   "doJumpId": i + 1, "params": [0, 0, 0, None, lat, lon, alt]}
                                  for i, (c, f, lat, lon, alt) in enumerate(items)]},
            "geoFence": {"version": 2, "polygons": [], "circles": []},
            "rallyPoints": {"version": 2, "points": []}}
    p = tmp_path / "m.plan"
    p.write_text(json.dumps(body))
    return str(p)


def _scenario(path):
    return parse({"scenario": {"name": "m", "kind": "mission", "duration_s": 60.0},
                  "mission": {"file": path}}, "test")


def test_take_off_and_land_at_zero_zero_mean_here(tmp_path):
    n, e = 10.0, 5.0
    lat, lon, _ = PROJ.to_geo(n, e, 0.0)
    path = _plan_file(tmp_path, [(22, 3, 0.0, 0.0, 4.0),  # take off here to 4 m
                                 (16, 3, lat, lon, 6.0),  # a waypoint 10 m north, 5 m east, at 6 m
                                 (21, 3, 0.0, 0.0, 0.0)])  # land here
    plan = build_plan(_scenario(path), PROJ)
    np.testing.assert_allclose(plan.path_N[0], [0.0, 0.0, -4.0])  # the take-off altitude, at home
    np.testing.assert_allclose(plan.path_N[1], [0.0, 0.0, -4.0])  # take-off item: home, not (0, 0) on Earth
    np.testing.assert_allclose(plan.path_N[2], [n, e, -6.0], atol=0.01)
    np.testing.assert_allclose(plan.goal_N, [n, e, 0.0], atol=0.01)  # lands below the waypoint
    np.testing.assert_allclose(plan.waypoints_N, [[n, e, -6.0]], atol=0.01)
    assert plan.takeoff_alt_m == pytest.approx(4.0)


def test_positions_given_are_flown_where_they_are(tmp_path):
    lat, lon, _ = PROJ.to_geo(-3.0, 8.0, 0.0)
    path = _plan_file(tmp_path, [(22, 3, PROJ.ref_lat_deg, PROJ.ref_lon_deg, 5.0), (16, 3, lat, lon, 5.0),
                                 (21, 3, lat, lon, 0.0)])
    plan = build_plan(_scenario(path), PROJ)
    np.testing.assert_allclose(plan.path_N[1:], [[0, 0, -5.0], [-3.0, 8.0, -5.0], [-3.0, 8.0, 0.0]], atol=0.01)
    np.testing.assert_allclose(plan.goal_N, [-3.0, 8.0, 0.0], atol=0.01)
