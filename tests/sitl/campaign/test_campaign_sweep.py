"""Campaign files: deterministic expansion, and bad files refused before any run starts."""
from pathlib import Path

import pytest

from sitl.campaign import CampaignError, parse, run_campaign
from sitl.campaign.sweep import load

RUNNERS = Path(__file__).with_name("fake_runners.py")


def camp(sweep: dict, **c):
    return parse({"campaign": {"name": "t", "scenario": "stage2-hover", **c}, "sweep": sweep})


SWEEP = {"fault.rotor": [1, 2, 3, 4], "fault.time_s": {"min": 2.0, "max": 6.0},
         "fault.lost_fraction": [1.0], "articulation": ["full"]}


def test_random_expansion_is_deterministic_and_stable():
    a = camp(SWEEP, runs=50, seed=1).expand()
    b = camp(SWEEP, runs=50, seed=1).expand()
    assert [(s.overrides, s.seed) for s in a] == [(s.overrides, s.seed) for s in b]
    c = camp(SWEEP, runs=50, seed=2).expand()
    assert [s.overrides for s in a] != [s.overrides for s in c]
    # run i depends only on (seed, i): growing the campaign keeps every earlier run
    more = camp(SWEEP, runs=80, seed=1).expand()
    assert [(s.run_id, s.overrides, s.seed) for s in more[:50]] == [(s.run_id, s.overrides, s.seed) for s in a]
    times = [s.overrides["fault.time_s"] for s in a]
    assert all(2.0 <= x <= 6.0 for x in times) and len(set(times)) == 50
    assert {s.overrides["fault.rotor"] for s in a} == {1, 2, 3, 4}
    assert all(s.overrides["scenario"] == "stage2-hover" for s in a)
    assert len({s.seed for s in a}) == 50


def test_grid_expansion():
    g = camp({"fault.rotor": [1, 2], "fault.lost_fraction": {"min": 0.5, "max": 1.0, "step": 0.25},
              "articulation": "full"}).expand()
    assert camp({"fault.rotor": [1, 2]}).mode == "grid"
    assert [(s.overrides["fault.rotor"], s.overrides["fault.lost_fraction"]) for s in g] == \
        [(1, 0.5), (1, 0.75), (1, 1.0), (2, 0.5), (2, 0.75), (2, 1.0)]
    assert all(s.overrides["articulation"] == "full" for s in g)
    rep = camp({"fault.rotor": [1, 2]}, runs=5).expand()  # the grid again, fresh seeds
    assert [s.overrides["fault.rotor"] for s in rep] == [1, 2, 1, 2, 1]
    assert len({s.seed for s in rep}) == 5
    seeds = camp({"fault.rotor": [1], "seed": [10, 11]}).expand()
    assert [s.seed for s in seeds] == [10, 11] and "seed" not in seeds[0].overrides
    sc = camp({"scenario": ["stage2-hover", "stage2-waypoints"]}).expand()
    assert [s.scenario for s in sc] == ["stage2-hover", "stage2-waypoints"]


@pytest.mark.parametrize("sweep, c, match", [
    ({"fault.rotr": [1, 2]}, {"runs": 4}, "fault.rotr"),
    ({"fault.rotor": []}, {"runs": 4}, "empty list"),
    ({"fault.time_s": {"min": 5, "max": 1}}, {"runs": 4}, "above max"),
    ({"fault.time_s": {"min": 1, "max": 5}}, {}, "runs is required"),
    ({"fault.rotor": [1]}, {"runs": 0}, "positive integer"),
    ({"fault.rotor": [1]}, {"runner": "nocolon"}, "module:function"),
])
def test_bad_campaign_files_are_refused(sweep, c, match):
    with pytest.raises(CampaignError, match=match):
        camp(sweep, **c)


def test_unknown_parameter_refused_before_any_run(tmp_path, monkeypatch):
    marker = tmp_path / "marker"
    monkeypatch.setenv("M4_TEST_MARKER", str(marker))
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nname = "bad"\nscenario = "stage2-hover"\nruns = 4\n'
                 f'runner = "{RUNNERS}:touch"\n[sweep]\n"fault.rotor" = [1, 2]\n"wind.speed" = [1.0]\n')
    with pytest.raises(CampaignError, match="wind.speed"):
        run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False)
    assert not marker.exists() and not (tmp_path / "out" / "results.csv").exists()
    # a known key with a value the scenario refuses is caught up front too
    f.write_text(f'[campaign]\nname = "bad"\nscenario = "stage2-hover"\n'
                 f'runner = "{RUNNERS}:touch"\n[sweep]\n"fault.rotor" = [4, 5]\n')
    with pytest.raises(CampaignError, match="fault.rotor"):
        run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False)
    f.write_text('[campaign]\nname = "bad"\nscenario = "no-such-scenario"\n[sweep]\n"fault.rotor" = [1]\n')
    with pytest.raises(CampaignError, match="no-such-scenario"):
        run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False,
                     runner=f"{RUNNERS}:touch")
    f.write_text('[campaign]\nname = "bad"\nscenario = "stage2-hover"\nrunner = "nowhere.mod:fn"\n'
                 '[sweep]\n"fault.rotor" = [1]\n')
    with pytest.raises(CampaignError, match="cannot be imported"):
        run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False)
    assert not marker.exists()


def test_not_toml_is_refused(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[campaign\nname=")
    with pytest.raises(CampaignError, match="not valid TOML"):
        load(str(f))
    with pytest.raises(CampaignError, match="cannot read"):
        load(str(tmp_path / "missing.toml"))


def test_example_campaigns_are_valid():
    from sitl.campaign.sweep import validate_plan
    examples = sorted(Path(__file__).parents[3].joinpath("sitl", "campaign", "examples").glob("*.toml"))
    assert examples
    for f in examples:
        c = load(str(f))
        plan = c.expand()
        validate_plan(c, plan)
        assert len(plan) == c.runs


@pytest.mark.parametrize("axis,value,why", [
    ("fault.lost_fraction", '{min = 0.5, max = 1.5}', "outside"),  # draws may miss 1.5; the axis does not
    ("turn.angle_deg", "[30, 60]", "flies no turn"),  # a hover has no turn to apply it to
    ("wind.north_m_s", "[5, 45]", "outside"),
    ("fault.rotor", "[0, 1]", "rotors 1..4"),
    ("wind.gust_std_m_s", "[0.0, 6.0]", r"outside \[0.0, 5.0\]"),  # beyond MIL-HDBK-1797 severe
    # turbulence on a flight without the plant's aerodynamics (a second axis turns them off)
    ("wind.gust_std_m_s", '[1.5]\n"aero" = [false]', "needs the plant aerodynamics"),
    ("fault.progressive", '[false, "maybe"]', "true or false"),
])
def test_an_axis_the_runner_cannot_apply_is_refused_before_any_run(tmp_path, monkeypatch, axis, value, why):
    marker = tmp_path / "marker"
    monkeypatch.setenv("M4_TEST_MARKER", str(marker))
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nname = "bad"\nscenario = "stage2-hover"\nruns = 3\nseed = 2\n'
                 f'runner = "{RUNNERS}:touch"\n[sweep]\n"{axis}" = {value}\n')
    with pytest.raises(CampaignError, match=why) as e:
        run_campaign(str(f), out_dir=tmp_path / "out", workers=1, progress=False)
    assert str(f) in str(e.value) and axis in str(e.value)
    assert not marker.exists() and not (tmp_path / "out" / "results.csv").exists()


def test_scenario_files_beside_a_campaign_are_found_from_any_working_directory(tmp_path, monkeypatch):
    from sitl.scenarios.schema import load as load_scenario
    camp = load(str(Path(__file__).parents[3] / "sitl" / "campaign" / "examples" / "envelope.toml"))
    files = next(d for d in camp.dims if d.key == "scenario").values
    assert "sitl/campaign/examples/envelope/hover.toml" in files  # from the repository's root
    monkeypatch.chdir(tmp_path)  # a cluster node's own working directory
    assert [load_scenario(f).name for f in files][:2] == ["envelope-hover", "envelope-climb"]
    (tmp_path / "mine.toml").write_text('[scenario]\nname = "mine"\n')
    (tmp_path / "c.toml").write_text('[campaign]\nname = "c"\nruns = 2\n[sweep]\n"scenario" = ["mine.toml"]\n')
    outside = load(str(tmp_path / "c.toml")).dims[0].values
    assert outside == (str(tmp_path / "mine.toml"),)  # outside the repository: absolute
