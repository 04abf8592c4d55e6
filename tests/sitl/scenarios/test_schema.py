"""Scenario files are refused before any simulation when they cannot be flown."""
import math
from pathlib import Path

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


HOVER = '[scenario]\nname="x"\n'


@pytest.mark.parametrize("body,key,why", [
    # a fault schedule that overlaps itself or names a rotor twice at one time
    (HOVER + "[[fault]]\ntime_s=2\nrotor=4\n[[fault]]\ntime_s=2\nrotor=4\nlost_fraction=0.5\n",
     "fault[1].time_s", "rotor 4 already fails at 2 s (fault[0])"),
    (HOVER + "[[fault]]\ntime_s=[1, 3]\nrotor=2\n[[fault]]\ntime_s=2.5\nrotor=2\n",
     "fault[1].time_s", "rotor 2 already fails at 1..3 s"),
    ('[scenario]\nname="x"\nkind="waypoints"\n[waypoints]\npoints_N=[[0,0,-5],[5,0,-5]]\n'
     "[[fault]]\nat_waypoint=2\nrotor=1\n[[fault]]\nat_waypoint=2\nrotor=1\n",
     "fault[1].at_waypoint", "already fails at waypoint 2"),
    # wind or turbulence outside what the model supports
    (HOVER + "[wind]\nN=[45, 0, 0]\n", "wind.N[0]", "steady wind per axis"),
    (HOVER + "[wind]\ngust_std_m_s=6\n", "wind.gust_std_m_s", "outside [0.0, 5.0]"),
    (HOVER + "[wind]\nN=[20, 15, 0]\n", "wind.N", "horizontal mean wind 25.0 m/s"),
    # a rotor that does not exist, a fraction outside [0, 1]
    (HOVER + "[[fault]]\ntime_s=1\nrotor=0\n", "fault[0].rotor", "rotors 1..4"),
    (HOVER + "[[fault]]\ntime_s=1\nlost_fraction=-0.2\n", "fault[0].lost_fraction", "outside [0.0, 1.0]"),
    (HOVER + "[[fault]]\ntime_s=1\nrotor=2.5\n", "fault[0].rotor", "integer"),
    (HOVER + "truth_state=1\n", "scenario.truth_state", "true or false"),
    ('[scenario]\nname="x"\nkind="waypoints"\n[waypoints]\npoints_N=[[0,0,-5]]\n'
     "[[fault]]\nat_waypoint=1\nprogressive=true\n", "fault[0].progressive", "needs a fixed time_s"),
])
def test_bad_schedules_and_settings_are_refused_naming_key_and_file(tmp_path, body, key, why):
    path = _write(tmp_path, body)
    with pytest.raises(ScenarioError) as e:
        schema.load(path)
    assert key in str(e.value) and path in str(e.value) and why in str(e.value)


def test_faults_on_different_rotors_at_one_time_are_a_valid_schedule(tmp_path):
    s = schema.load(_write(tmp_path, HOVER + "[[fault]]\ntime_s=2\nrotor=1\n[[fault]]\ntime_s=2\nrotor=3\n"))
    assert [(f.rotor, f.time_s) for f in s.faults] == [(1, 2.0), (3, 2.0)]


def test_an_override_that_breaks_the_schedule_or_the_model_is_refused(tmp_path):
    path = _write(tmp_path, HOVER + "[[fault]]\ntime_s=2\nrotor=1\n[[fault]]\ntime_s=2\nrotor=3\n")
    s = schema.load(path)
    with pytest.raises(ScenarioError, match=r"fault\[1\].time_s: rotor 2 already fails") as e:
        schema.apply_overrides(s, {"fault.rotor": 2})  # both faults on rotor 2 at t = 2
    assert path in str(e.value)
    for key, v, why in [("wind.north_m_s", 31.0, "outside"), ("wind.N", [0, 0, -40], "steady wind"),
                        ("turn.angle_deg", 45, "flies no turn"), ("fault.lost_fraction", 1.2, "outside"),
                        ("truth_state", "maybe", "true or false")]:
        with pytest.raises(ScenarioError, match=why) as e:
            schema.apply_overrides(s, {key: v})
        assert key in str(e.value) and path in str(e.value)


def test_one_table_drives_parse_overrides_and_the_toml_writer():
    # every overridable plain key is a row of KEYS, and the writer emits every row of the
    # sections it writes: a scenario written out and read back is the same scenario
    assert set(schema.OVERRIDE_KEYS) >= {k.override for k in schema.KEYS if k.override}
    s = schema.apply_overrides(schema.load("agile-90"), {"turn.angle_deg": 75.0, "wind.east_m_s": -3.0,
                                                         "truth_state": "true"})
    d = schema.to_toml_dict(s)
    for k in schema.KEYS:
        section, name = k.toml.split(".")
        if section in d:
            assert name in d[section], k.toml
    assert schema.parse(d, s.source) == s


def test_a_progressive_loss_flies_in_thirds_two_seconds_apart():
    import numpy as np

    from sitl.scenarios.runner import resolve_faults
    s = schema.apply_overrides(schema.load("rotor-loss-hover"), {"fault.lost_fraction": 0.66,
                                                                 "fault.progressive": True, "fault.rotor": 2})
    steps = [(t, f.rotor, round(f.lost_fraction, 4)) for t, f in resolve_faults(s, np.random.default_rng(0))]
    assert steps == [(2.0, 2, 0.22), (4.0, 2, 0.44), (6.0, 2, 0.66)]
    assert schema.to_toml_dict(s)["fault"][0]["progressive"] is True
    sudden = schema.apply_overrides(s, {"fault.progressive": False})
    assert [(t, f.lost_fraction) for t, f in resolve_faults(sudden, np.random.default_rng(0))] == [(2.0, 0.66)]


@pytest.mark.parametrize("fault,key,why", [
    ("5@3", "fault[0].rotor", "rotors 1..4"),  # a rotor the M4 does not have
    ("2@3:1.5", "fault[0].lost_fraction", "outside [0.0, 1.0]"),
    ("2@3:-0.1", "fault[0].lost_fraction", "outside [0.0, 1.0]"),
])
def test_m4_fly_refuses_a_fault_it_cannot_inject_before_anything_flies(tmp_path, fault, key, why):
    from sitl.scenarios.cli import fly_mission
    plan = str(Path(__file__).parents[3] / "missions" / "square_10m.plan")
    with pytest.raises(ScenarioError) as e:
        fly_mission(plan, [fault], 0.0, None, 1, {}, str(tmp_path / "runs"), False, True)
    assert key in str(e.value) and plan in str(e.value) and why in str(e.value)
    assert not (tmp_path / "runs").exists()  # no run folder: nothing flew
