"""The scenario's [faults] table and `afsmc sil --fault/--seed`: every key validated by name,
bad input refused with the key and the problem, the option replacing the table's key."""

from __future__ import annotations

import pytest

from afsmc.errors import ScenarioError, UserError
from afsmc.faultspec import Burst, Delay, Prob, Window, cli_overrides
from afsmc.scenario import load_scenario


def _faults(*sets: str):
    return load_scenario("paper-known", list(sets)).faults


def test_no_faults_table_means_no_fault_is_active():
    f = load_scenario("paper-known").faults
    assert not f.active and f.rearm == "after_link_s:0.1" and f.esc_hold_s == 0.02


def test_every_kind_parses_in_its_compact_form_with_a_direction():
    f = _faults("faults.loss=0.02", "faults.burst_loss=0.01:0.5@from_board",
                "faults.delay=1:1@to_board", "faults.duplicate=0.1", "faults.reorder=0.2",
                "faults.corrupt=0.05@to_board", "faults.outage=40:0.1", "faults.board_reset=30",
                "faults.rearm=never", "faults.esc_hold_s=0.05", "faults.seed=7")
    assert f.loss == Prob(0.02, "both")
    assert f.burst_loss == Burst(0.01, 0.5, "from_board")
    assert f.delay == Delay(1, 1, "to_board")
    assert f.corrupt == Prob(0.05, "to_board")
    assert f.outage == (Window(40.0, 0.1),) and f.board_reset == (30.0,)
    assert f.rearm_after_s is None and f.rearm == "never" and f.esc_hold_s == 0.05 and f.seed == 7
    assert f.active


def test_tables_and_lists_are_taken_too():
    f = load_scenario("paper-known", ['faults.loss={p = 0.01, direction = "from_board"}',
                                      'faults.delay={periods = 2, jitter = 1}',
                                      'faults.outage=["50:0.2", "10:0.1"]']).faults
    assert f.loss == Prob(0.01, "from_board") and f.delay == Delay(2, 1, "both")
    assert [w.start_s for w in f.outage] == [10.0, 50.0]


@pytest.mark.parametrize("setting, key, words", [
    ("faults.lost=0.1", "faults.lost", "unknown key"),
    ("faults.loss=1.5", "faults.loss", "probability must be in 0..1"),
    ("faults.loss=0.1@sideways", "faults.loss (after @)", "unknown direction 'sideways'"),
    ("faults.delay=0.5", "faults.delay", "whole number of control periods"),
    ("faults.delay=-1", "faults.delay", "must be in 0..1000"),
    ("faults.burst_loss=0.2", "faults.burst_loss", "P_ENTER:P_EXIT"),
    ("faults.burst_loss=0.2:0", "faults.burst_loss", "never leave the bad state"),
    ("faults.outage=40", "faults.outage", "START_S:LENGTH_S"),
    ("faults.outage=40:0", "faults.outage", "length must be > 0 s"),
    ("faults.outage=4000:1", "faults.outage", "after the run's end"),
    ("faults.board_reset=-1", "faults.board_reset", "must be inside the run"),
    ("faults.rearm=sometimes", "faults.rearm", "\"never\" or \"after_link_s:X\""),
    ("faults.rearm=after_link_s:-1", "faults.rearm", "must be >= 0 s"),
    ("faults.esc_hold_s=-0.1", "faults.esc_hold_s", "must be >= 0 s"),
    ("faults.seed=-3", "faults.seed", "must be in 0.."),
    ("faults.loss={q = 0.1}", "faults.loss.q", "unknown key"),
    ("faults=3", "faults", "expected a table"),
])
def test_bad_faults_are_refused_naming_the_key(setting, key, words):
    with pytest.raises(ScenarioError) as e:
        load_scenario("paper-known", [setting])
    assert e.value.key == key and words in e.value.problem


def test_overlapping_windows_are_refused():
    with pytest.raises(ScenarioError, match="overlap"):
        _faults('faults.outage=["40:1", "40.5:1"]')


def test_the_fault_option_replaces_the_tables_key_and_seed_sets_the_seed(tmp_path):
    sc = tmp_path / "s.toml"
    from importlib import resources

    base = resources.files("afsmc.scenarios").joinpath("paper-known.toml").read_text()
    sc.write_text(base + '\n[faults]\nloss = 0.5\nseed = 1\n')
    over = cli_overrides(["loss=0.01@to_board"], 9)
    f = load_scenario(str(sc), over).faults
    assert f.loss == Prob(0.01, "to_board") and f.seed == 9


@pytest.mark.parametrize("text, words", [("lossy=0.1", "unknown kind 'lossy'"),
                                         ("loss", "expected KIND=VALUE"),
                                         ("loss=", "expected KIND=VALUE")])
def test_a_bad_fault_option_is_refused_with_the_problem(text, words):
    with pytest.raises(UserError, match=words):
        cli_overrides([text], None)


# ---------------------------------------------------------------- sensor faults

def _sensor_faults(*sets: str):
    return load_scenario("t200-bar30", list(sets)).faults


def test_every_sensor_fault_parses_in_its_compact_and_table_forms():
    f = _sensor_faults('faults.sensor_off=["30:1", "10:0.5"]', "faults.sensor_stuck=20:1",
                       "faults.sensor_garbage=40:2", "faults.sensor_delayed=0.2:50:5",
                       'faults.sensor_intermittent={p = 0.3, window = "60:10"}')
    got = [(s.kind, s.window.start_s, s.window.length_s, s.value) for s in f.sensor]
    assert got == [("sensor_off", 10.0, 0.5, 0.0), ("sensor_stuck", 20.0, 1.0, 0.0),
                   ("sensor_off", 30.0, 1.0, 0.0), ("sensor_garbage", 40.0, 2.0, 0.0),
                   ("sensor_delayed", 50.0, 5.0, 0.2), ("sensor_intermittent", 60.0, 10.0, 0.3)]
    assert f.sensor_active and not f.link_active and f.active
    assert f.describe()["sensor_delayed"] == [{"start_s": 50.0, "length_s": 5.0, "s": 0.2}]


@pytest.mark.parametrize("setting, key, words", [
    ("faults.sensor_off=20", "faults.sensor_off", "\"START_S:LENGTH_S\""),
    ("faults.sensor_stuck=0.2:20:1", "faults.sensor_stuck", "\"START_S:LENGTH_S\""),
    ("faults.sensor_delayed=20:1", "faults.sensor_delayed", "\"S:START_S:LENGTH_S\""),
    ("faults.sensor_delayed=2:20:1", "faults.sensor_delayed", "the delay must be in (0, 1] s"),
    ("faults.sensor_delayed=0:20:1", "faults.sensor_delayed", "the delay must be in (0, 1] s"),
    ("faults.sensor_intermittent=1.5:20:1", "faults.sensor_intermittent (probability)",
     "probability must be in 0..1"),
    ("faults.sensor_garbage=200:1", "faults.sensor_garbage", "after the run's end"),
    ("faults.sensor_off={window = \"1:1\", p = 0.1}", "faults.sensor_off.p", "unknown key"),
    ("faults.sensor_delayed={window = \"1:1\"}", "faults.sensor_delayed.s", "missing required key"),
    ("faults.sensor_off=true", "faults.sensor_off", "\"START_S:LENGTH_S\" or a table, got bool"),
])
def test_bad_sensor_faults_are_refused_naming_the_key(setting, key, words):
    with pytest.raises(ScenarioError) as e:
        load_scenario("t200-bar30", [setting])
    assert e.value.key == key and words in e.value.problem


def test_two_sensor_faults_at_once_are_refused():
    with pytest.raises(ScenarioError, match="one sensor fault at a time"):
        _sensor_faults("faults.sensor_off=10:2", "faults.sensor_stuck=11:1")


def test_a_sensor_fault_without_the_sensor_mode_is_refused_naming_it():
    with pytest.raises(ScenarioError) as e:
        load_scenario("paper-known", ["faults.sensor_stuck=10:1"])
    assert e.value.key == "faults.sensor_stuck" and "needs the sensor mode" in e.value.problem


@pytest.mark.parametrize("setting, key", [("sensor.lost_timeout_s=-1", "sensor.lost_timeout_s"),
                                          ("sensor.gate_m=101", "sensor.gate_m"),
                                          ("sensor.stuck_repeats=10001", "sensor.stuck_repeats")])
def test_the_boards_sensor_checks_are_refused_out_of_their_range(setting, key):
    with pytest.raises(ScenarioError) as e:
        load_scenario("t200-bar30", [setting])
    assert e.value.key == key


def test_the_scenarios_sensor_check_defaults_are_the_boards_parameter_defaults():
    from afsmc import params
    from afsmc.firmware import convert

    values = convert.sensor_mode_param_values(convert.sensor_mode_words(load_scenario("t200-bar30")))
    for field in ("health_timeout_us", "health_gate_um", "health_stuck_n"):
        p = params.by_host_role(f"sensor_words.{field}")
        assert values[p.name] == p.default, field
