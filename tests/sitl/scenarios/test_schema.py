"""Scenario files are refused before any simulation when they cannot be flown."""
import math

import pytest

from sitl.scenarios import schema
from sitl.scenarios.metrics import point_to_polyline, turn_floor_m
from sitl.scenarios.schema import ScenarioError

import numpy as np


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


def test_every_builtin_loads_and_the_thesis_matrix_is_complete():
    names = schema.builtin_names()
    for n in ("stage1-forward", "stage1-waypoints", "stage2-hover", "stage2-waypoints",
              "agile-30", "agile-60", "agile-90", "agile-120"):
        assert n in names
        schema.load(n)
    s = schema.load("stage2-hover")
    assert [(f.time_s, f.lost_fraction) for f in s.faults] == [(1.0, 0.33), (3.0, 0.66), (5.0, 1.0)]
    assert schema.load("stage1-forward").faults[0].time_window_s == (3.825, 3.925)


@pytest.mark.parametrize("body,key", [
    ('[scenario]\nname="x"\nbogus=1\n', "scenario.bogus"),
    ('[scenario]\nname="x"\nduration_s="long"\n', "scenario.duration_s"),
    ('[scenario]\nname="x"\nduration_s=-3\n', "scenario.duration_s"),
    ('[scenario]\nname="x"\n[[fault]]\ntime_s=1\nrotor=5\n', "fault[0].rotor"),
    ('[scenario]\nname="x"\n[[fault]]\ntime_s=1\nlost_fraction=1.5\n', "fault[0].lost_fraction"),
    ('[scenario]\nname="x"\narticulation="both"\n', "scenario.articulation"),
    ('[scenario]\nname="x"\n[wheels]\nn=4\n', "wheels"),
    ('[scenario]\nname="x"\nkind="waypoints"\n', "waypoints.points_N"),
])
def test_bad_scenarios_are_refused_naming_key_and_file(tmp_path, body, key):
    path = _write(tmp_path, body)
    with pytest.raises(ScenarioError) as e:
        schema.load(path)
    assert key in str(e.value) and path in str(e.value)


def test_broken_toml_is_refused_with_the_file_named(tmp_path):
    path = _write(tmp_path, "[scenario\nname=")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        schema.load(path)


def test_overrides_apply_and_unknown_keys_are_refused():
    s = schema.load("stage2-hover")
    o = schema.apply_overrides(s, schema.parse_set_args(["fault.rotor=2", "fault.time_s=2.5", "seed=7"]))
    assert {f.rotor for f in o.faults} == {2}
    assert [f.time_s for f in o.faults] == [2.5, 4.5, 6.5]
    assert o.seed == 7
    with pytest.raises(ScenarioError, match="unknown scenario parameter"):
        schema.parse_set_args(["fault.colour=red"])
    with pytest.raises(ScenarioError, match="fault.rotor"):
        schema.apply_overrides(s, {"fault.rotor": 5})


def test_resolved_scenario_round_trips_through_toml(tmp_path):
    import tomli_w
    s = schema.load("stage1-waypoints")
    p = tmp_path / "r.toml"
    p.write_bytes(tomli_w.dumps(schema.to_toml_dict(s)).encode())
    again = schema.load(str(p))
    assert again.faults == s.faults and again.waypoints == s.waypoints and again.criteria == s.criteria


def test_turn_floor_and_polyline_distance():
    # 120 deg heading change at 7 m/s with T/W = 200/58.86: floor = v^2/a (sec 60 - 1) = v^2/a
    a = 9.81 * math.sqrt((200 / 58.86) ** 2 - 1)
    assert turn_floor_m(7.0, 120.0, 200 / 58.86) == pytest.approx(49 / a, rel=1e-9)
    assert a == pytest.approx(31.9, abs=0.1)
    poly = np.array([[0.0, 0, 0], [10, 0, 0], [10, 10, 0]])
    assert point_to_polyline(np.array([5.0, 2, 0]), poly) == pytest.approx(2.0)
    assert point_to_polyline(np.array([12.0, 5, 0]), poly) == pytest.approx(2.0)
