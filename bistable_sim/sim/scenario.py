"""
Scenarios: a YAML file that scripts a run, times in simulated seconds.

```yaml
name: paper_regimes
parameters: {belt_speed: 0.1, normal_load: 1.0, zeta: 0.01}   # any run parameters
initial: {z: 3.2, z_dot: 0.0}
duration: 150.0
actions:
  - {t: 50.0, belt_speed: 0.33}
  - {t: 120.0, reset: true}
  - {t: 130.0, normal_load: 1.5}
```

Each action takes effect at exactly its ``t`` (``sim.runtime``): ``belt_speed``/``normal_load``
as a command (COMMAND_APPLIED), a model parameter (``zeta``, ``alpha``, ``mu_s``, ``mu_k``,
``d``, ``omega``, ``h``) as a parameter change (PARAMETERS_CHANGED), ``reset: true`` as a reset
(RESET, next segment); several keys in one action apply in the order written. The whole file is
checked before anything runs: unknown keys, times out of order or past ``duration``, and
values out of range are a ``ScenarioError`` whose one-line message names the file and line.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from bistable_sim.core.params import Params
from bistable_sim.sim.parameters import COMMANDED, MODEL_FIELDS, PARAM_SPECS, check_parameter, model_params
from bistable_sim.sim.runtime import RESET, Action, Simulation
from bistable_sim.sim.timeline import NS_PER_S

TOP_KEYS = ("name", "description", "parameters", "initial", "duration", "actions")
INITIAL_KEYS = {"z": "z0", "z_dot": "z_dot0"}
ACTION_KEYS = (*COMMANDED, *MODEL_FIELDS)
# Parameters a scenario may not set: where files go is the caller's business, and a scenario
# cannot name itself.
NOT_IN_SCENARIO = ("bag_dir", "bag_name", "scenario", "exit_at_end")
MAX_DURATION_S = 1e7


class ScenarioError(Exception):
    """A scenario file that cannot be run; the message is one line naming the file and line."""


@dataclass(frozen=True)
class Scenario:
    """
    A checked scenario.

    ``values`` the run parameters at start (defaults filled in), ``given`` those the file sets
    itself (``parameters`` and ``initial``), ``duration_s`` [s simulated], ``actions`` in time
    order, ``path`` the file it came from.
    """

    name: str
    description: str
    values: dict[str, Any]
    given: dict[str, Any]
    duration_s: float
    actions: tuple[Action, ...]
    path: str

    @property
    def end_ns(self) -> int:
        """Return the duration in ns of simulated time."""
        return round(self.duration_s * NS_PER_S)

    def simulation(self, **overrides: Any) -> Simulation:
        """Return a fresh ``Simulation`` of this scenario; ``overrides`` replace parameter values (e.g. ``sample_rate``)."""
        for name, value in overrides.items():
            check_parameter(name, value)
        return Simulation({**self.values, **overrides}, actions=self.actions, end_ns=self.end_ns)


def _mapping(node: yaml.Node, where: str, fail: Any) -> list[tuple[str, yaml.Node, yaml.Node]]:
    if not isinstance(node, yaml.MappingNode):
        fail(node, f"{where} must be a mapping")
    items = []
    seen = set()
    for key, value in node.value:
        if not isinstance(key, yaml.ScalarNode):
            fail(key, f"{where}: keys must be names")
        if key.value in seen:
            fail(key, f"{where}: {key.value!r} given twice")
        seen.add(key.value)
        items.append((key.value, key, value))
    return items


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Read and check the scenario at ``path``; ``ScenarioError`` (one line: file, line, what) if it is not valid."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"cannot read scenario {str(path)!r}: {err}") from err
    return parse_scenario(text, str(path))


def parse_scenario(text: str, source: str = "<scenario>") -> Scenario:
    """Check scenario YAML ``text`` (``source`` names it in messages) and return the ``Scenario``."""

    def fail(node: yaml.Node | None, message: str) -> None:
        line = "" if node is None else f":{node.start_mark.line + 1}"
        raise ScenarioError(f"{source}{line}: {message}")

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ScenarioError(f"{source}{line}: not valid YAML: {problem}") from err
    if root is None:
        raise ScenarioError(f"{source}: empty scenario (needs at least duration)")
    constructor = yaml.SafeLoader("")

    def value_of(node: yaml.Node) -> Any:
        return constructor.construct_object(node, deep=True)

    def number(node: yaml.Node, what: str) -> float:
        value = value_of(node)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(node, f"{what} must be a number, got {value!r}")
        return float(value)

    def parameter(node: yaml.Node, name: str, where: str) -> Any:
        spec = PARAM_SPECS[name]
        value = value_of(node)
        if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        try:
            return check_parameter(name, value)
        except ValueError as err:
            fail(node, f"{where}: {err}")
        return None

    top = dict((k, (kn, vn)) for k, kn, vn in _mapping(root, "the scenario", fail))
    for key, (key_node, _) in top.items():
        if key not in TOP_KEYS:
            fail(key_node, f"unknown key {key!r} (expected one of {', '.join(TOP_KEYS)})")
    values = {name: spec.default for name, spec in PARAM_SPECS.items()}
    given: dict[str, Any] = {}
    if "parameters" in top:
        for name, key_node, value_node in _mapping(top["parameters"][1], "parameters", fail):
            if name not in PARAM_SPECS or name in NOT_IN_SCENARIO:
                allowed = [n for n in PARAM_SPECS if n not in NOT_IN_SCENARIO]
                fail(key_node, f"parameters: unknown parameter {name!r} (expected one of {', '.join(allowed)})")
            values[name] = given[name] = parameter(value_node, name, "parameters")
    if "initial" in top:
        for key, key_node, value_node in _mapping(top["initial"][1], "initial", fail):
            if key not in INITIAL_KEYS:
                fail(key_node, f"initial: unknown key {key!r} (expected z, z_dot)")
            values[INITIAL_KEYS[key]] = given[INITIAL_KEYS[key]] = parameter(value_node, INITIAL_KEYS[key],
                                                                             f"initial {key}")
    try:
        params = model_params(values)
    except ValueError as err:
        fail(top.get("parameters", (None, root))[1], f"parameters: {err}")
    if "duration" not in top:
        fail(root, "missing key 'duration' (simulated seconds the run lasts)")
    duration_node = top["duration"][1]
    duration = number(duration_node, "duration")
    if not (math.isfinite(duration) and 0.0 < duration <= MAX_DURATION_S):
        fail(duration_node, f"duration must be finite and in (0, {MAX_DURATION_S:g}] s, got {duration!r}")
    actions = _actions(top["actions"][1] if "actions" in top else None, duration, params, values,
                       fail=fail, number=number, parameter=parameter, value_of=value_of)
    name = str(value_of(top["name"][1])) if "name" in top else Path(source).stem
    description = str(value_of(top["description"][1])) if "description" in top else ""
    return Scenario(name=name, description=description, values=values, given=given, duration_s=duration,
                    actions=tuple(actions), path=source)


def _actions(node: yaml.Node | None, duration: float, params: Params, values: dict[str, Any], *,
             fail: Any, number: Any, parameter: Any, value_of: Any) -> list[Action]:
    if node is None:
        return []
    if not isinstance(node, yaml.SequenceNode):
        fail(node, "actions must be a list of mappings like {t: 50.0, belt_speed: 0.33}")
    actions: list[Action] = []
    t_last = 0.0
    initial = params
    for index, item in enumerate(node.value):
        where = f"actions[{index}]"
        entries = _mapping(item, where, fail)
        keys = {k: (kn, vn) for k, kn, vn in entries}
        if "t" not in keys:
            fail(item, f"{where}: missing 't' (simulated seconds)")
        t_node = keys["t"][1]
        t = number(t_node, f"{where}: t")
        if not (math.isfinite(t) and 0.0 <= t <= duration):
            fail(t_node, f"{where}: t must be finite and in [0, duration = {duration:g}] s, got {t!r}")
        if t < t_last:
            fail(t_node, f"{where}: t = {t:g} s is before the previous action's t = {t_last:g} s (times must not decrease)")
        t_last = t
        t_ns = round(t * NS_PER_S)
        changes = [(k, kn, vn) for k, kn, vn in entries if k != "t"]
        if not changes:
            fail(item, f"{where}: nothing to do (give reset: true or one of {', '.join(ACTION_KEYS)})")
        for key, key_node, value_node in changes:
            if key == RESET:
                if value_of(value_node) is not True:
                    fail(value_node, f"{where}: reset must be true, got {value_of(value_node)!r}")
                params = initial.replace(V=values["belt_speed"], n=values["normal_load"])
                actions.append(Action(t_ns, RESET, None, "scenario"))
                continue
            if key not in ACTION_KEYS:
                fail(key_node, f"{where}: unknown key {key!r} (expected t, reset or one of {', '.join(ACTION_KEYS)})")
            value = parameter(value_node, key, where)
            try:
                params = params.replace(**{COMMANDED.get(key, key): value})
            except ValueError as err:
                fail(value_node, f"{where}: {err}")
            if key in MODEL_FIELDS:
                initial = initial.replace(**{key: value})
            actions.append(Action(t_ns, key, value, "scenario"))
    return actions
