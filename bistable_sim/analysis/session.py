"""
The whole analysis of one recording: read, split into segments, classify, compare with the model.

``analyze_bag`` reads a bag with ``bag.reader`` (states by the fast path, events, the run's
parameters from ``custom_data`` key ``bistable_sim.params``) and hands the arrays to
``analyze_series``, which does the numerics on arrays only.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from bistable_sim.analysis.compare import Prediction, compare, predict
from bistable_sim.analysis.segments import Segment, split_segments
from bistable_sim.analysis.series import (
    AnalysisError,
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
from bistable_sim.bag.schemas import SLIDER_STATE, STICK_SLIP_EVENT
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
        """Return the predicted attractor (None if not computed or not one of ``core.attractors.Attractor``)."""
        if self.prediction is None:
            return None
        try:
            return Attractor(str(self.prediction.attractor.get("attractor")))
        except ValueError:
            return None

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

    def as_dict(self) -> dict[str, Any]:
        """Return the JSON object of ``analyze_bag --json``: ``{"bag", "params", "convergence", "segments"}``."""
        return json_ready({
            "bag": self.path,
            "params": self.params.as_dict(),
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
    found: dict[str, Any] = {}
    for name in (f.name for f in fields(Params)):
        given = [key for key in (name, _NODE_NAMES.get(name)) if key is not None and key in values]
        if len({json.dumps(values[key]) for key in given}) > 1:
            raise AnalysisError(f"custom_data {reader.PARAMS_KEY!r} gives {name} twice: "
                                + ", ".join(f"{key}={values[key]!r}" for key in given))
        if given:
            found[name] = values[given[0]]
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


def analyze_bag(path: str | os.PathLike[str], *, options: ConvergenceOptions | None = None,
                with_model: bool = True, progress: Any = None) -> BagAnalysis:
    """
    Read the bag at ``path`` and analyse it.

    ``progress`` is None or a ``ProgressBar`` (it gets a stage per step). Raises
    ``bag.BagError`` for a bag that cannot be read and ``AnalysisError`` for one whose
    content cannot be analysed (among others: more than one SliderState or StickSlipEvent
    topic, i.e. several nodes in one bag).
    """
    options = options or ConvergenceOptions()
    meta = reader.read_metadata(path)
    for msgtype in (SLIDER_STATE, STICK_SLIP_EVENT):
        topics = sorted(name for name, t in meta["topics"].items() if t["type"] == msgtype)
        if len(topics) > 1:
            # The reader merges them; two nodes' samples interleaved are not one motion.
            raise AnalysisError(f"the bag has {len(topics)} topics of type {msgtype} ({', '.join(topics)}); "
                                "analyze_bag analyses the recording of one node")
    params, node_params = params_from_metadata(meta["custom_data"])
    if progress is not None:
        progress.stage("reading states")
    state_records = reader.read_states(path, progress=progress)
    if progress is not None:
        progress.stage("reading events")
    event_records, commands = reader.read_events(path, progress=progress)
    states = states_from_records(state_records)
    events = events_from_records(event_records, commands)
    if progress is not None:
        progress.stage("analysing segments")
    segments = analyze_series(states, events, params, options=options, with_model=with_model,
                              progress=progress, sample_interval_ns=_sample_interval_ns(node_params))
    if progress is not None:
        progress.close()
    return BagAnalysis(str(Path(path)), params, node_params, states, events, segments, options)
