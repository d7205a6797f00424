"""
Recordings computed offline with the core integrator, in the node's bag layout.

``simulate_recording`` runs ``core.hybrid.advance`` through a plan of commands as the sim node
does (samples every ``1/sample_rate`` s of simulated time, exact events, a
``COMMAND_APPLIED`` event where a command takes effect) and returns the records the node
would publish; ``write_recording`` stores them as a bag with ``bag.recorder`` and
``bag.cdr``, on the node's topics. Used by the benchmarks and the tests to produce bags of
known content without ROS.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bistable_sim import __version__
from bistable_sim.analysis.series import EventKind
from bistable_sim.bag.cdr import STATE_DTYPE, encode_states
from bistable_sim.bag.recorder import BagRecorder, params_custom_data
from bistable_sim.bag.schemas import SLIDER_STATE, STICK_SLIP_EVENT, typestore
from bistable_sim.core import hybrid, model
from bistable_sim.core.model import Phase
from bistable_sim.core.params import Params

STATE_TOPIC = "/state"
EVENT_TOPIC = "/events"
_COMMAND_FIELDS = {"belt_speed": "V", "normal_load": "n"}


@dataclass(frozen=True)
class Step:
    """One stretch of a plan: apply ``command`` (``"belt_speed"``/``"normal_load"``/``"reset"``) with ``value`` (None: none), then run ``duration_s`` of simulated time."""

    duration_s: float
    command: str | None = None
    value: float = 0.0


def _event_record(event: hybrid.Event | None, *, kind: int, tau: float, z: float, z_dot: float,
                  R: float, params: Params, segment: int, command: str = "", value: float = 0.0,
                  phases: tuple[int, int] | None = None) -> dict[str, Any]:
    before, after = phases if phases is not None else (int(event.phase_before), int(event.phase_after))
    return {
        "stamp_ns": round(tau / params.omega * 1e9), "segment": segment, "kind": kind, "tau": tau,
        "z": z, "z_dot": z_dot, "contact_force": R, "phase_before": before, "phase_after": after,
        "belt_speed": params.V, "normal_load": params.n, "command": command, "value": value,
    }


def _fill_states(out: np.ndarray, samples: np.ndarray, params: Params, segment: int) -> None:
    tau, z, z_dot, phase = samples[:, 0], samples[:, 1], samples[:, 2], samples[:, 3].astype(np.int64)
    out["stamp_ns"] = np.round(tau / params.omega * 1e9).astype(np.int64)
    out["segment"] = segment
    out["tau"], out["z"], out["z_dot"] = tau, z, z_dot
    out["x"] = params.h * z
    out["x_dot"] = params.h * params.omega * z_dot
    for i in range(samples.shape[0]):
        ph = Phase(int(phase[i]))
        zi, vi = float(z[i]), float(z_dot[i])
        out["contact_force"][i] = model.contact_force(zi, vi, params)
        out["friction_force"][i] = model.friction_force(zi, vi, ph, params)
        out["friction_coefficient"][i] = model.friction_coefficient_in_phase(vi, ph, params)
    out["belt_speed"], out["normal_load"] = params.V, params.n
    out["phase"] = phase
    out["stick"] = phase == int(Phase.STICK)


def simulate_recording(params: Params, plan: Sequence[Step], *, sample_rate: float = 200.0,
                       z0: float = 0.1, z_dot0: float = 0.0) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """
    Simulate ``plan`` from ``(z0, z_dot0)`` and return ``(states, events)`` as the node records them.

    ``states`` is a structured array (k,) of ``bag.cdr.STATE_DTYPE``; ``events`` a list of
    dicts with the ``StickSlipEvent`` fields (``stamp_ns`` for the header stamp). Samples are
    at ``t = j/sample_rate`` s of simulated time; a reset restores ``(z0, z_dot0)`` and the
    initial parameters and increments ``segment``, keeping the time line running.
    """
    initial = params
    state = hybrid.initial_state(z0, z_dot0, params)
    dtau_sample = params.omega / sample_rate
    chunks: list[np.ndarray] = []
    events: list[dict[str, Any]] = []
    segment = 0
    next_sample = 0
    for step in plan:
        if step.command == "reset":
            segment += 1
            params = initial
            state = hybrid.initial_state(z0, z_dot0, params, tau0=state.tau)
            events.append(_event_record(None, kind=int(EventKind.RESET), tau=state.tau, z=state.z,
                                        z_dot=state.z_dot, R=model.contact_force(state.z, state.z_dot, params),
                                        params=params, segment=segment,
                                        phases=(int(state.phase), int(state.phase))))
        elif step.command is not None:
            params = params.replace(**{_COMMAND_FIELDS[step.command]: step.value})
            events.append(_event_record(None, kind=int(EventKind.COMMAND_APPLIED), tau=state.tau, z=state.z,
                                        z_dot=state.z_dot, R=model.contact_force(state.z, state.z_dot, params),
                                        params=params, segment=segment, command=step.command,
                                        value=step.value, phases=(int(state.phase), int(state.phase))))
        tau_end = state.tau + step.duration_s * params.omega
        last_sample = int(np.floor(tau_end / dtau_sample + 1e-9))
        sample_taus = np.arange(next_sample, last_sample + 1) * dtau_sample
        if next_sample == 0 and sample_taus.size and sample_taus[0] <= state.tau:
            row = np.array([[state.tau, state.z, state.z_dot, float(state.phase)]])
            first = np.zeros(1, dtype=STATE_DTYPE)
            _fill_states(first, row, params, segment)
            chunks.append(first)
            sample_taus = sample_taus[1:]
        result = hybrid.advance(state, tau_end - state.tau, params, sample_taus=sample_taus)
        if result.status != hybrid.STATUS_OK:
            raise RuntimeError(f"simulation failed at tau={result.state.tau}: {result.message}")
        for event in result.events:
            events.append(_event_record(event, kind=int(event.kind), tau=event.tau, z=event.z,
                                        z_dot=event.z_dot, R=event.contact_force, params=params,
                                        segment=segment))
        rows = np.zeros(result.samples.shape[0], dtype=STATE_DTYPE)
        _fill_states(rows, result.samples, params, segment)
        chunks.append(rows)
        next_sample = last_sample + 1
        state = result.state
    return np.concatenate(chunks), events


def _encode_events(events: Sequence[dict[str, Any]]) -> list[bytes]:
    store = typestore()
    msg_type = store.types[STICK_SLIP_EVENT]
    header_type = store.types["std_msgs/msg/Header"]
    time_type = store.types["builtin_interfaces/msg/Time"]
    payloads = []
    for e in events:
        sec, nanosec = divmod(int(e["stamp_ns"]), 1_000_000_000)
        msg = msg_type(
            header=header_type(stamp=time_type(sec=sec, nanosec=nanosec), frame_id="belt"),
            segment=int(e["segment"]), kind=int(e["kind"]), tau=float(e["tau"]), z=float(e["z"]),
            z_dot=float(e["z_dot"]), contact_force=float(e["contact_force"]),
            phase_before=int(e["phase_before"]), phase_after=int(e["phase_after"]),
            belt_speed=float(e["belt_speed"]), normal_load=float(e["normal_load"]),
            command=str(e["command"]), value=float(e["value"]),
        )
        payloads.append(bytes(store.serialize_cdr(msg, STICK_SLIP_EVENT)))
    return payloads


def write_recording(folder: str | os.PathLike[str], states: np.ndarray, events: Sequence[dict[str, Any]],
                    params: Params, *, node_params: dict[str, Any] | None = None,
                    state_topic: str = STATE_TOPIC, event_topic: str = EVENT_TOPIC) -> Path:
    """
    Write ``states`` and ``events`` (from ``simulate_recording``) as a bag in ``folder``.

    The run's parameters go to ``custom_data`` (``bistable_sim.params``: the ``Params``
    fields plus ``node_params``). Messages are logged at their header stamps, merged in time
    order. Returns the bag folder.
    """
    custom = params_custom_data({**params.as_dict(), **(node_params or {})}, __version__)
    state_payloads = encode_states(states)
    event_payloads = _encode_events(events)
    stamps = [(int(s), 0, i) for i, s in enumerate(states["stamp_ns"])]
    stamps += [(int(e["stamp_ns"]), 1, i) for i, e in enumerate(events)]
    stamps.sort()
    with BagRecorder(folder, custom_data=custom) as recorder:
        recorder.add_topic(state_topic, SLIDER_STATE)
        recorder.add_topic(event_topic, STICK_SLIP_EVENT)
        for stamp, which, i in stamps:
            if which == 0:
                recorder.write(state_topic, state_payloads[i], stamp)
            else:
                recorder.write(event_topic, event_payloads[i], stamp)
    return Path(folder)
