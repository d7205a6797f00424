"""
The whole analysis of one recording: read, split into segments, classify, compare with the model.

``analyze_bag`` reads a bag with ``bag.reader`` (states by the fast path, events, the run's
parameters) and hands the arrays to ``analyze_series``, which does the numerics on arrays only.

The node's topics are found by message type (``select_node``), under a namespace when the
bag holds several nodes. The run's parameters come from the node's in-band parameter topic
(``RunParameters``), else from the bag's metadata (``custom_data`` key
``bistable_sim.params``), each field overridable with ``--param NAME=VALUE``. The messages are
the truth: where the metadata or the parameters disagree with the states (e.g. ``V``), the
states win and the disagreement is one of the analysis' warnings.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim.analysis.compare import Prediction, compare, predict
from bistable_sim.analysis.segments import Segment, split_segments
from bistable_sim.analysis.series import (
    AnalysisError,
    EventKind,
    EventSeries,
    StateSeries,
    events_from_records,
    json_ready,
    states_from_records,
)
from bistable_sim.analysis.steady import (
    NOT_CONVERGED,
    ConvergenceOptions,
    SteadyState,
    classify_segment,
)
from bistable_sim.bag import reader
from bistable_sim.bag.schemas import RUN_PARAMETERS, SLIDER_STATE, STICK_SLIP_EVENT
from bistable_sim.core.attractors import Attractor
from bistable_sim.core.params import Params

Progress = Callable[[int, int], None]



@dataclass(frozen=True)
class SegmentAnalysis:
    """One segment: where it is, what was measured, what the model predicts, and both side by side."""

    segment: Segment
    steady: SteadyState
    prediction: Prediction | None
    comparison: dict[str, dict[str, float | None]] = field(default_factory=dict)

    @property
    def predicted_attractor(self) -> Attractor | None:
        """Return the predicted attractor (None if not computed)."""
        if self.prediction is None:
            return None
        return self.prediction.attractor.attractor

    @property
    def attractor_agrees(self) -> bool | None:
        """Tell whether the measured attractor is the predicted one (None: not converged or no prediction)."""
        predicted = self.predicted_attractor
        if predicted is None or self.steady.attractor == NOT_CONVERGED:
            return None
        return predicted == self.steady.attractor

    def as_dict(self) -> dict[str, Any]:
        """Return the segment as the JSON object of ``analyze_bag --json``."""
        seg, st = self.segment, self.steady
        figures = st.as_dict()
        return json_ready({
            "index": seg.index,
            "cause": seg.cause,
            "t_start_ns": seg.t_start_ns,
            "t_end_ns": seg.t_end_ns,
            "belt_speed": seg.params.V,
            "normal_load": seg.params.n,
            "attractor": st.attractor,
            "period": st.period,
            "period_s": None if st.period is None else st.period / seg.params.omega,
            "z_min": st.z_min,
            "z_max": st.z_max,
            "z_dot_min": st.z_dot_min,
            "z_dot_max": st.z_dot_max,
            "stick_fraction": st.stick_fraction,
            "stick_onset_z": st.stick_onset_z,
            "stick_to_slip_z": st.stick_to_slip_z,
            "min_contact_force": st.min_contact_force,
            "reason": st.reason,
            "gaps": figures.get("gaps"),
            "steady": figures,
            "initial_state": {"tau": seg.tau0, "z": seg.z0, "z_dot": seg.z_dot0},
            "n_samples": seg.n_samples,
            "params": seg.params.as_dict(),
            "predicted": None if self.prediction is None else self.prediction.as_dict(),
            "predicted_attractor": self.predicted_attractor,
            "attractor_agrees": self.attractor_agrees,
            "comparison": self.comparison,
        })


@dataclass(frozen=True)
class BagAnalysis:
    """A whole recording analysed: the run's parameters, its series and its segments."""

    path: str
    params: Params
    node_params: dict[str, Any]
    states: StateSeries
    events: EventSeries
    segments: list[SegmentAnalysis]
    options: ConvergenceOptions
    params_source: str = "metadata"
    topics: dict[str, str | None] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """
        Return the JSON object of ``analyze_bag --json``: ``{"bag", "params", "convergence", "segments", ...}``.

        ``params_source`` says where the parameters came from (``topic``, ``metadata``,
        ``--param``, joined with ``+`` when overridden); ``topics`` the node's topics used;
        ``warnings`` the disagreements found (one line each).
        """
        return json_ready({
            "bag": self.path,
            "params": self.params.as_dict(),
            "params_source": self.params_source,
            "topics": self.topics,
            "warnings": list(self.warnings),
            "node_params": self.node_params,
            "convergence": asdict(self.options),
            "n_states": len(self.states),
            "n_events": len(self.events),
            "segments": [s.as_dict() for s in self.segments],
        })


# The node stores its ROS parameters: the commanded ``Params`` fields go by their command names.
_NODE_NAMES = {"V": "belt_speed", "n": "normal_load"}


def params_from_metadata(custom_data: dict[str, str]) -> tuple[Params, dict[str, Any]]:
    """
    Return the run's ``Params`` and its other (node) parameters from a bag's ``custom_data``.

    The key ``bistable_sim.params`` holds JSON of every ``Params`` field (``V`` and ``n`` may
    be given by the node's parameter names ``belt_speed`` and ``normal_load``) plus the node's
    own parameters. A missing key or field, or ``V``/``n`` given twice with different
    values, is an ``AnalysisError`` (no silent defaults).
    """
    text = custom_data.get(reader.PARAMS_KEY)
    if text is None:
        raise AnalysisError(f"the bag has no run parameters (custom_data key {reader.PARAMS_KEY!r} is missing)")
    try:
        values = json.loads(text)
    except json.JSONDecodeError as err:
        raise AnalysisError(f"custom_data {reader.PARAMS_KEY!r} is not valid JSON: {err}") from err
    if not isinstance(values, dict):
        raise AnalysisError(f"custom_data {reader.PARAMS_KEY!r} must be a JSON object, got {type(values).__name__}")
    found = _params_from_values(values, f"custom_data {reader.PARAMS_KEY!r}")
    missing = [f.name for f in fields(Params) if f.name not in found]
    if missing:
        raise AnalysisError(f"custom_data {reader.PARAMS_KEY!r} lacks the parameters {', '.join(missing)}")
    try:
        params = Params(**found)
    except ValueError as err:
        raise AnalysisError(f"custom_data {reader.PARAMS_KEY!r}: {err}") from err
    used = {*found, *_NODE_NAMES.values()}
    return params, {k: v for k, v in values.items() if k not in used}


def _sample_interval_ns(node_params: dict[str, Any]) -> float | None:
    """Return the node's sample grid spacing [ns] from its ``sample_rate`` parameter (None if absent or bad)."""
    rate = node_params.get("sample_rate")
    if isinstance(rate, (int, float)) and not isinstance(rate, bool) and 0 < rate < float("inf"):
        return 1e9 / rate
    return None


def analyze_series(states: StateSeries, events: EventSeries, params: Params, *,
                   options: ConvergenceOptions | None = None, with_model: bool = True,
                   progress: Progress | None = None,
                   sample_interval_ns: float | None = None) -> list[SegmentAnalysis]:
    """
    Analyse recorded series: split into segments, classify each, compare with the model.

    ``params`` are the run's initial parameters; ``with_model=False`` skips the prediction.
    ``progress(done, total)`` is called once per segment. ``sample_interval_ns`` is the
    node's sample grid spacing (from its ``sample_rate``), against which missing samples are
    found (``analysis.gaps``); None: each segment's median spacing.
    """
    options = options or ConvergenceOptions()
    segments = split_segments(states, events, params)
    results = []
    for k, seg in enumerate(segments):
        s, e = seg.state_slice, seg.event_slice
        steady = classify_segment(states.slice(s.start, s.stop), events.slice(e.start, e.stop),
                                  omega=seg.params.omega, options=options,
                                  sample_interval_ns=sample_interval_ns,
                                  t_start_ns=seg.t_start_ns, t_end_ns=seg.t_end_ns)
        start_known = math.isfinite(seg.z0) and math.isfinite(seg.z_dot0)
        prediction = predict(seg.params, seg.z0, seg.z_dot0) if with_model and start_known else None
        comparison = compare(steady, prediction) if prediction is not None else {}
        results.append(SegmentAnalysis(seg, steady, prediction, comparison))
        if progress is not None:
            progress(k + 1, len(segments))
    return results


PARAM_FLAG = "--param NAME=VALUE"
PARAM_NAMES = tuple(f.name for f in fields(Params))
"""Names ``--param`` takes: the ``Params`` fields (``belt_speed``/``normal_load`` also name ``V``/``n``)."""


@dataclass(frozen=True)
class NodeTopics:
    """The topics of one node in a bag: its namespace, states, events and parameters (None: not recorded)."""

    namespace: str
    state: str
    events: str | None
    parameters: str | None

    def as_dict(self) -> dict[str, str | None]:
        """Return ``{"namespace", "state", "events", "parameters"}``."""
        return {"namespace": self.namespace, "state": self.state, "events": self.events,
                "parameters": self.parameters}


def _namespace(topic: str) -> str:
    return topic.rsplit("/", 1)[0] or "/"


def _normalise_namespace(namespace: str) -> str:
    return "/" + namespace.strip("/") if namespace.strip("/") else "/"


def select_node(bag: reader.Bag, namespace: str | None = None) -> NodeTopics:
    """
    Find the node's topics by message type, in ``namespace`` when given (or when there are several).

    A node's SliderState, StickSlipEvent and RunParameters topics share its namespace
    (``/state`` -> ``/``, ``/robot1/state`` -> ``/robot1``); unrelated topics are ignored.
    Several SliderState topics and no ``namespace`` is an ``AnalysisError`` naming the
    namespaces and ``--namespace``.
    """
    states = bag.require_type(SLIDER_STATE)
    if namespace is None:
        if len(states) > 1:
            spaces = sorted({_namespace(t) for t in states})
            raise AnalysisError(
                f"the bag has {len(states)} topics of type {SLIDER_STATE} ({', '.join(states)}); "
                "analyze_bag analyses the recording of one node: choose it with --namespace "
                f"({' or '.join(spaces)})")
        namespace = _namespace(states[0])
    namespace = _normalise_namespace(namespace)

    def pick(msgtype: str, required: bool) -> str | None:
        mine = [t for t in bag.topics_of_type(msgtype) if _namespace(t) == namespace]
        if len(mine) > 1:
            raise AnalysisError(f"namespace {namespace} has {len(mine)} topics of type {msgtype} "
                                f"({', '.join(mine)}); analyze_bag analyses the recording of one node")
        if mine:
            return mine[0]
        if required:
            have = bag.topics_of_type(msgtype)
            where = f"; the bag has {', '.join(have)}" if have else ""
            raise AnalysisError(f"the bag has no topic of type {msgtype} in namespace {namespace}{where}")
        return None

    if not any(_namespace(t) == namespace for t in states):
        raise AnalysisError(f"the bag has no topic of type {SLIDER_STATE} in namespace {namespace}; "
                            f"its {SLIDER_STATE} topics: {', '.join(states)}")
    events = pick(STICK_SLIP_EVENT, bool(bag.topics_of_type(STICK_SLIP_EVENT)))
    return NodeTopics(namespace, pick(SLIDER_STATE, True), events, pick(RUN_PARAMETERS, False))


def parse_param_overrides(items: list[str] | None) -> dict[str, float]:
    """
    Parse ``--param NAME=VALUE`` items into ``{Params field: value}``; ``ValueError`` names the bad one.

    ``belt_speed`` and ``normal_load`` are accepted for ``V`` and ``n``; each value is checked
    against the parameter's range.
    """
    from bistable_sim.core.params import check_value

    out: dict[str, float] = {}
    aliases = {v: k for k, v in _NODE_NAMES.items()}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = aliases.get(name.strip(), name.strip())
        if not sep or name not in PARAM_NAMES:
            raise ValueError(f"--param takes NAME=VALUE with NAME one of {', '.join(PARAM_NAMES)} "
                             f"(or belt_speed, normal_load), got {item!r}")
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"--param {name}: VALUE must be a number, got {text!r}") from None
        check_value(name, value)
        out[name] = value
    return out


def _params_from_values(values: dict[str, Any], where: str) -> dict[str, Any]:
    """Return the ``Params`` fields found in a parameter mapping (node names allowed), checked for duplicates."""
    found: dict[str, Any] = {}
    for name in PARAM_NAMES:
        given = [key for key in (name, _NODE_NAMES.get(name)) if key is not None and key in values]
        if len({json.dumps(values[key]) for key in given}) > 1:
            raise AnalysisError(f"{where} gives {name} twice: "
                                + ", ".join(f"{key}={values[key]!r}" for key in given))
        if given:
            found[name] = values[given[0]]
    return found


def resolve_params(bag: reader.Bag, node: NodeTopics, overrides: dict[str, float] | None = None
                   ) -> tuple[Params, dict[str, Any], str, list[str]]:
    """
    Return ``(params, node_params, source, warnings)`` for the node's run.

    Taken from the first message of the node's parameter topic, else the bag's metadata
    (``custom_data``); ``overrides`` (from ``--param``) replace single fields. No source at
    all, or fields missing from every source, is an ``AnalysisError`` naming ``--param``.
    """
    overrides = dict(overrides or {})
    warnings: list[str] = []
    found: dict[str, Any] = {}
    node_params: dict[str, Any] = {}
    source = ""
    if node.parameters is not None:
        messages = reader.read_parameters(bag, topics=[node.parameters])
        if messages:
            values = messages[0][1]
            found = _params_from_values(values, f"the parameter topic {node.parameters}")
            used = {*found, *_NODE_NAMES.values(), "stamp_ns", "segment"}
            node_params = {k: v for k, v in values.items() if k not in used}
            source = "topic"
    if not source and reader.PARAMS_KEY in bag.custom_data:
        try:
            params, node_params = params_from_metadata(bag.custom_data)
            found, source = params.as_dict(), "metadata"
        except AnalysisError as err:
            if not overrides:
                raise
            warnings.append(f"{err}; using --param")
            partial = json.loads(bag.custom_data[reader.PARAMS_KEY]) if _is_json_object(
                bag.custom_data[reader.PARAMS_KEY]) else {}
            found, source = _params_from_values(partial, f"custom_data {reader.PARAMS_KEY!r}"), "metadata"
    if overrides:
        found.update(overrides)
        source = f"{source}+--param" if source else "--param"
    if not source:
        raise AnalysisError(
            f"the bag has no run parameters (no {RUN_PARAMETERS} topic, no custom_data key "
            f"{reader.PARAMS_KEY!r}): give them with {PARAM_FLAG} ({', '.join(PARAM_NAMES)})")
    missing = [name for name in PARAM_NAMES if name not in found]
    if missing:
        raise AnalysisError(f"the run parameters ({source}) lack {', '.join(missing)}: give them with {PARAM_FLAG}")
    try:
        params = Params(**found)
    except (TypeError, ValueError) as err:
        raise AnalysisError(f"the run parameters ({source}): {err}") from err
    return params, node_params, source, warnings


def _is_json_object(text: str) -> bool:
    try:
        return isinstance(json.loads(text), dict)
    except json.JSONDecodeError:
        return False


def _check_against_states(params: Params, source: str, states: StateSeries, events: EventSeries
                          ) -> tuple[Params, list[str]]:
    """
    Compare ``V`` and ``n`` with the first state's ``belt_speed`` and ``normal_load``; the states win.

    Skipped when a command or reset takes effect at or before the first state (then the
    state carries the commanded value, not the initial one).
    """
    if len(states) == 0:
        return params, []
    t0 = int(states.stamp_ns[0])
    if len(events) and np.any(np.isin(events.kind, (EventKind.COMMAND_APPLIED, EventKind.RESET))
                              & (events.stamp_ns <= t0)):
        return params, []
    warnings, fixed = [], {}
    for name, column in (("V", states.belt_speed), ("n", states.normal_load)):
        recorded = float(column[0])
        if recorded != getattr(params, name):
            warnings.append(f"the run parameters ({source}) say {name} = {getattr(params, name)!r}, the states say "
                            f"{recorded!r}: using the states' value")
            fixed[name] = recorded
    return (params.replace(**fixed) if fixed else params), warnings


def analyze_bag(path: str | os.PathLike[str], *, options: ConvergenceOptions | None = None,
                with_model: bool = True, progress: Any = None, namespace: str | None = None,
                overrides: dict[str, float] | None = None) -> BagAnalysis:
    """
    Read the bag at ``path`` and analyse it.

    ``progress`` is None or a ``ProgressBar`` (it gets a stage per step); ``namespace``
    chooses the node where the bag holds several; ``overrides`` (``--param``) replace single
    run parameters. Raises ``bag.BagError`` for a bag that cannot be read and
    ``AnalysisError`` for one whose content cannot be analysed (among others: several nodes
    and no ``namespace``; no run parameters anywhere).
    """
    options = options or ConvergenceOptions()
    bag = reader.open_bag(path)
    node = select_node(bag, namespace)
    params, node_params, source, warnings = resolve_params(bag, node, overrides)
    if node.events is None:
        bag.require_type(STICK_SLIP_EVENT)  # the reader's error, listing the bag's topics
    warnings = [*bag.warnings, *warnings]
    if progress is not None:
        progress.stage("reading states")
    state_records = reader.read_states(bag, progress=progress, topics=[node.state])
    if progress is not None:
        progress.stage("reading events")
    event_records, commands = reader.read_events(bag, progress=progress, topics=[node.events])
    states = states_from_records(state_records)
    events = events_from_records(event_records, commands)
    params, disagreements = _check_against_states(params, source, states, events)
    warnings += disagreements
    if progress is not None:
        progress.stage("analysing segments")
    segments = analyze_series(states, events, params, options=options, with_model=with_model,
                              progress=progress, sample_interval_ns=_sample_interval_ns(node_params))
    if progress is not None:
        progress.close()
    return BagAnalysis(str(Path(path)), params, node_params, states, events, segments, options,
                       params_source=source, topics=node.as_dict(), warnings=tuple(warnings))


def many_summary_text(results: list[dict[str, Any]]) -> str:
    """
    Return the one table ``analyze_bag`` prints for several bags: a row per segment of each bag.

    ``results`` holds per bag either ``{"json": BagAnalysis.as_dict(), ...}`` or ``{"bag", "error"}``.
    """
    header = (f"{'bag':<28} {'seg':>3} {'t_start [s]':>11} {'V':>7} {'n':>7} {'attractor':<14} {'period':>14} "
              f"{'predicted':>14} {'rel.diff':>9} {'stick':>7}  model")
    lines = [f"{len(results)} bags, {sum('error' in r for r in results)} not analysed", header]

    def fmt(value: float | None, digits: int) -> str:
        return "-" if value is None else f"{value:.{digits}g}"

    for result in results:
        if "error" in result:
            lines.append(f"{_short(result['bag']):<28} {'-':>3} error: {result['error']}")
            continue
        data = result["json"]
        for seg in data["segments"]:
            period = seg["comparison"].get("period", {})
            model = seg["predicted_attractor"] or "-"
            if seg["attractor_agrees"] is False:
                model += " (DISAGREES)"
            lines.append(
                f"{_short(data['bag']):<28} {seg['index']:>3} {seg['t_start_ns'] * 1e-9:>11.3f} "
                f"{seg['belt_speed']:>7.4g} {seg['normal_load']:>7.4g} {seg['attractor']:<14} "
                f"{fmt(seg['period'], 10):>14} {fmt(period.get('predicted'), 10):>14} "
                f"{fmt(period.get('relative_difference'), 2):>9} {fmt(seg['stick_fraction'], 4):>7}  {model}")
    return "\n".join([*lines, "periods are dimensionless (tau = omega*t)"])


def _short(path: str, width: int = 28) -> str:
    return path if len(path) <= width else "..." + path[-(width - 3):]
