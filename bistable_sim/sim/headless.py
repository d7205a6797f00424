"""
A run without ROS or DDS: a ``Simulation`` driven as fast as the CPU allows, into memory or into a bag.

The bag is the node's (``bag.recorder``, topics ``/state`` and ``/events``, the same QoS
profiles, the run's parameters in ``custom_data``), with the very payloads the node would
publish (``sim.records``): analysis of a headless bag is analysis of what the node writes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim import __version__
from bistable_sim.bag.cdr import STATE_DTYPE
from bistable_sim.bag.recorder import BagRecorder, params_custom_data, qos_profile_yaml
from bistable_sim.bag.schemas import SLIDER_STATE, STICK_SLIP_EVENT
from bistable_sim.sim.parameters import PARAM_SPECS
from bistable_sim.sim.records import EventRecord, encode_output
from bistable_sim.sim.runtime import Output, Simulation
from bistable_sim.sim.timeline import NS_PER_S

STATE_TOPIC = "/state"
EVENT_TOPIC = "/events"
# The node's publishers: states KEEP_LAST 200, events KEEP_LAST 1000, both reliable, volatile.
STATE_QOS_YAML = qos_profile_yaml(depth=200)
EVENT_QOS_YAML = qos_profile_yaml(depth=1000)
# Simulated time per advance_to call (and progress update): the records do not depend on it.
CHUNK_NS = 10 * NS_PER_S
ROOM_CHECK = 4096

Progress = Callable[[int, int], None]


def write_output(recorder: BagRecorder, out: Output, *, state_topic: str = STATE_TOPIC,
                 event_topic: str = EVENT_TOPIC) -> None:
    """
    Write one ``Output`` to ``recorder``, logged at the header stamps, in the node's order (``encode_output``).

    States go in blocks (``BagRecorder.write_block``) of at most ``ROOM_CHECK`` messages (and at
    most the recorder's ``max_queued``). With backpressure: before each block and each event it
    waits until they fit the recorder's queue bounds (messages, bytes, log time), so a long run
    never outgrows the queue and nothing is dropped, however slow the writer thread is.
    """
    encoded = encode_output(out.states, out.events, out.payloads, out.size)
    buffer, size, stamps = encoded.states, encoded.size, encoded.stamps_ns
    block = min(ROOM_CHECK, recorder.max_queued)
    for lo, hi, payload, stamp in encoded.pieces():
        if payload is not None:
            _wait_for_room(recorder, 1)
            recorder.write(event_topic, payload, stamp)
            continue
        for start in range(lo, hi, block):
            end = min(hi, start + block)
            _wait_for_room(recorder, end - start)
            recorder.write_block(state_topic, buffer[start * size:end * size], size, stamps[start:end])


def _wait_for_room(recorder: BagRecorder, messages: int) -> None:
    while not recorder.wait_for_room(1.0, messages):
        pass  # the writer thread is working; wait_for_room returns at once if it failed


def run(sim: Simulation, *, end_ns: int | None = None, progress: Progress | None = None) -> tuple[np.ndarray, list[EventRecord]]:
    """
    Run ``sim`` to ``end_ns`` (default its own ``end_ns``) and return everything it produced.

    Returns ``(states, events)``: ``STATE_DTYPE`` rows (k,) and the event records, in time order.
    """
    states: list[np.ndarray] = []
    events: list[EventRecord] = []
    for out in _chunks(sim, end_ns, progress):
        if len(out.states):
            states.append(out.states)
        events.extend(out.events)
    return (np.concatenate(states) if states else np.zeros(0, dtype=STATE_DTYPE)), events


def run_to_bag(sim: Simulation, folder: str | os.PathLike[str], *, end_ns: int | None = None,
               progress: Progress | None = None, extra_custom_data: dict[str, str] | None = None,
               recorder_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """
    Run ``sim`` to ``end_ns`` (default its own) recording to a new bag in ``folder``; return the recorder's status.

    ``custom_data`` holds the run's parameter values (``bistable_sim.params``), as the node's bags do.
    ``recorder_options`` are passed to ``BagRecorder`` (e.g. its queue bounds); the run waits
    for the recorder, so nothing is dropped whatever they are.
    """
    custom = params_custom_data(sim.values, __version__)
    custom.update(extra_custom_data or {})
    with BagRecorder(Path(folder), custom_data=custom, **dict(recorder_options or {})) as recorder:
        recorder.add_topic(STATE_TOPIC, SLIDER_STATE, qos_profile=STATE_QOS_YAML)
        recorder.add_topic(EVENT_TOPIC, STICK_SLIP_EVENT, qos_profile=EVENT_QOS_YAML)
        for out in _chunks(sim, end_ns, progress):
            write_output(recorder, out)
    return recorder.status()


def write_bag(folder: str | os.PathLike[str], states: np.ndarray, events: Sequence[EventRecord | Mapping[str, Any]],
              values: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """
    Write given records as the node's bag (``/state``, ``/events``, the run's parameter values in ``custom_data``).

    For records a run produced and then altered (samples left out, values damaged): ``states``
    ``STATE_DTYPE`` rows, ``events`` ``EventRecord`` values or dicts of their fields; ``values``
    the parameter values (missing ones are the defaults). Returns the recorder's status.
    """
    merged = {name: spec.default for name, spec in PARAM_SPECS.items()}
    merged.update(values or {})
    records = [e if isinstance(e, EventRecord) else EventRecord(**e) for e in events]
    with BagRecorder(Path(folder), custom_data=params_custom_data(merged, __version__)) as recorder:
        recorder.add_topic(STATE_TOPIC, SLIDER_STATE, qos_profile=STATE_QOS_YAML)
        recorder.add_topic(EVENT_TOPIC, STICK_SLIP_EVENT, qos_profile=EVENT_QOS_YAML)
        write_output(recorder, Output(states=states, events=records))
    return recorder.status()


def _chunks(sim: Simulation, end_ns: int | None, progress: Progress | None):
    end = sim.end_ns if end_ns is None else int(end_ns)
    if end is not None and sim.end_ns is not None:
        end = min(end, sim.end_ns)
    if end is None:
        raise ValueError("a headless run needs an end: give end_ns or a Simulation with one")
    yield sim.advance_to(sim.t_ns)
    while sim.t_ns < end and not sim.halted:
        yield sim.advance_to(min(end, sim.t_ns + CHUNK_NS))
        if progress is not None:
            progress(sim.t_ns, end)
    if sim.halted:
        yield sim.flush()
