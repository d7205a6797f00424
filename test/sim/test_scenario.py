"""Scenario files: the shipped ones load, every mistake is one line naming the file and line, before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from bistable_sim.core.hybrid import EventKind
from bistable_sim.sim.headless import run
from bistable_sim.sim.runtime import RESET
from bistable_sim.sim.scenario import ScenarioError, load_scenario, parse_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((REPO / "config" / "scenarios").glob("*.yaml"))

GOOD = """\
name: t
parameters: {belt_speed: 0.1, normal_load: 1, zeta: 0.01}
initial: {z: 3.2, z_dot: 0.0}
duration: 3.0
actions:
  - {t: 1.0, belt_speed: 0.33}
  - {t: 1.5, reset: true}
  - {t: 2.0, normal_load: 1.5, zeta: 0.02}
"""


def test_the_shipped_scenarios_load():
    names = {p.stem for p in SCENARIOS}
    assert {"paper_regimes", "belt_speed_hysteresis", "normal_load_detachment", "demo_regimes"} <= names
    for path in SCENARIOS:
        scenario = load_scenario(path)
        assert scenario.name == path.stem and scenario.duration_s > 0 and scenario.actions


def test_a_scenario_runs_its_actions_at_their_times():
    scenario = parse_scenario(GOOD, "good.yaml")
    assert scenario.values["normal_load"] == 1.0 and scenario.given == {
        "belt_speed": 0.1, "normal_load": 1.0, "zeta": 0.01, "z0": 3.2, "z_dot0": 0.0}
    assert [(a.t_ns, a.name, a.value) for a in scenario.actions] == [
        (1_000_000_000, "belt_speed", 0.33), (1_500_000_000, RESET, None),
        (2_000_000_000, "normal_load", 1.5), (2_000_000_000, "zeta", 0.02)]
    rows, events = run(scenario.simulation(sample_rate=100.0))
    assert rows["stamp_ns"][-1] == 3_000_000_000 and len(rows) == 301
    made = [(e.kind, e.stamp_ns) for e in events if e.kind >= EventKind.COMMAND_APPLIED]
    assert made == [(EventKind.COMMAND_APPLIED, 1_000_000_000), (EventKind.RESET, 1_500_000_000),
                    (EventKind.COMMAND_APPLIED, 2_000_000_000), (EventKind.PARAMETERS_CHANGED, 2_000_000_000)]


@pytest.mark.parametrize(("text", "message"), [
    (GOOD.replace("duration: 3.0", "duration: 3.0\nspeed: 2"), "bad.yaml:5: unknown key 'speed' (expected one of"),
    (GOOD.replace("{t: 1.5, reset: true}", "{t: 0.5, reset: true}"),
     "bad.yaml:7: actions[1]: t = 0.5 s is before the previous action's t = 1 s (times must not decrease)"),
    (GOOD.replace("{t: 2.0,", "{t: 4.0,"), "bad.yaml:8: actions[2]: t must be finite and in [0, duration = 3] s, got 4.0"),
    (GOOD.replace("belt_speed: 0.33", "belt_speed: -1"), "bad.yaml:6: actions[0]: belt_speed must be finite and in [0, 50], got -1.0"),
    (GOOD.replace("belt_speed: 0.33", "belt_speed: .nan"), "bad.yaml:6: actions[0]: belt_speed must be finite"),
    (GOOD.replace("belt_speed: 0.33", "gravity: 9.81"), "bad.yaml:6: actions[0]: unknown key 'gravity'"),
    (GOOD.replace("reset: true", "reset: yes please"), "bad.yaml:7: actions[1]: reset must be true, got 'yes please'"),
    (GOOD.replace("zeta: 0.01}", "zeta: 0.01, bag_dir: /x}"), "bad.yaml:2: parameters: unknown parameter 'bag_dir'"),
    (GOOD.replace("z: 3.2", "z: 300"), "bad.yaml:3: initial z: z0 must be finite and in [-100, 100], got 300.0"),
    (GOOD.replace("duration: 3.0", "duration: -1"), "bad.yaml:4: duration must be finite and in (0, 1e+07] s, got -1.0"),
    (GOOD.replace("duration: 3.0\n", ""), "bad.yaml:1: missing key 'duration'"),
    (GOOD.replace("{t: 1.0, ", "{"), "bad.yaml:6: actions[0]: missing 't'"),
    (GOOD.replace("zeta: 0.02}", "mu_k: 0.9}"), "bad.yaml:8: actions[2]: mu_k must be in [0, mu_s] = [0, 0.6], got 0.9"),
    (GOOD.replace("actions:", "actions: [\n"), "bad.yaml:"),
    ("", "bad.yaml: empty scenario"),
])
def test_mistakes_are_one_line_naming_the_line(text, message):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "bad.yaml")
    assert str(err.value).startswith(message), str(err.value)
    assert "\n" not in str(err.value)


def test_a_missing_file_is_an_error_naming_it(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path / "nope.yaml")
