"""The Foxglove live view: a WebSocket client speaking the Foxglove protocol receives the bytes logged."""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import numpy as np
import pytest

from bistable_sim.bag import cdr, schemas
from bistable_sim.ros.foxglove_view import FoxgloveError, FoxgloveView, layout
from bistable_sim.ros.testing import FoxgloveClient, free_port

REPO = Path(__file__).resolve().parents[2]
TOPICS = [("/state", schemas.SLIDER_STATE), ("/events", schemas.STICK_SLIP_EVENT),
          ("/diagnostics", schemas.DIAGNOSTIC_ARRAY), ("/parameters", schemas.RUN_PARAMETERS)]
TIMEOUT_S = 60.0


@pytest.fixture
def view():
    v = FoxgloveView(TOPICS, port=free_port())
    yield v
    v.close()


def states(n: int) -> np.ndarray:
    rows = np.zeros(n, dtype=cdr.STATE_DTYPE)
    rows["stamp_ns"] = np.arange(n) * 5_000_000
    rows["z"] = np.sin(np.arange(n) * 0.01)
    rows["z_dot"] = np.cos(np.arange(n) * 0.01)
    rows["phase"] = np.arange(n) % 2
    rows["stick"] = rows["phase"] == 1
    return rows


def test_client_sees_every_topic_with_its_ros2msg_schema_and_decodes_the_state_bytes(view):
    with FoxgloveClient(view.port, timeout=TIMEOUT_S) as client:
        check_client(view, client)


def check_client(view, client) -> None:
    client.wait(lambda: len(client.channels) == len(TOPICS), "four advertised channels")
    assert client.info is not None and client.info["name"] == "bistable_sim"
    for topic, msgtype in TOPICS:
        channel = client.channels[topic]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == ("cdr", msgtype, "ros2msg")
        assert channel["schema"] == schemas.mcap_schema(msgtype)
    client.subscribe("/state", 3)
    rows = states(500)
    payloads = cdr.encode_states(rows)
    # The subscription is served once the server has processed it, maybe in the middle of a
    # burst, and a slow client may miss some of a burst: log bursts until 100 frames arrived.
    deadline = time.monotonic() + TIMEOUT_S
    while len(client.frames) < 100:
        assert time.monotonic() < deadline, f"{len(client.frames)} of 100 states reached the client"
        for payload, stamp in zip(payloads, rows["stamp_ns"], strict=True):
            view.log("/state", payload, int(stamp))
        with contextlib.suppress(TimeoutError):
            while len(client.frames) < 100:  # what came of this burst, until 0.5 s pass without a frame
                client.read(0.5)
    sub_ids = {sub for sub, _, _ in client.frames}
    assert sub_ids == {3}
    decoded = cdr.decode_states([payload for _, _, payload in client.frames])
    by_stamp = {int(s): i for i, s in enumerate(rows["stamp_ns"])}
    for (_, log_time, _), row in zip(client.frames, decoded, strict=True):
        assert row == rows[by_stamp[log_time]]  # the bytes logged, under the log time given


def test_a_stalled_client_never_blocks_the_logger(view):
    with FoxgloveClient(view.port, timeout=TIMEOUT_S) as stalled, FoxgloveClient(view.port, timeout=TIMEOUT_S) as fresh:
        stalled.subscribe("/state", 1)  # ... and never reads again
        payload = cdr.encode_states(states(1))[0]
        for i in range(200_000):  # far more than the per-client backlog
            view.log("/state", payload, i)
        assert view.status()["messages_logged"] == 200_000
        fresh.subscribe("/state", 2)
        deadline = time.monotonic() + TIMEOUT_S
        while not fresh.frames:
            assert time.monotonic() < deadline
            view.log("/state", payload, 10**9)
            try:
                fresh.read(0.5)
            except TimeoutError:
                pass
        assert fresh.frames[0][2] == payload


def test_bad_address_port_or_port_in_use_is_a_foxglove_error(view):
    with pytest.raises(FoxgloveError, match="foxglove_port must be an integer in"):
        FoxgloveView(TOPICS, port=70000)
    with pytest.raises(FoxgloveError, match="foxglove_address must be an IP address"):
        FoxgloveView(TOPICS, port=free_port(), address="my laptop")
    with pytest.raises(FoxgloveError, match=f"cannot serve Foxglove on 127.0.0.1:{view.port}"):
        FoxgloveView(TOPICS, port=view.port)


def test_shipped_layout_is_the_generated_one_and_names_real_fields():
    shipped = json.loads((REPO / "config" / "foxglove" / "bistable_sim.json").read_text())
    assert shipped == json.loads(layout().to_json())
    text = json.dumps(shipped)
    fields = set(schemas.shared_typestore().fielddefs[schemas.SLIDER_STATE][1][i][0]
                 for i in range(len(schemas.shared_typestore().fielddefs[schemas.SLIDER_STATE][1])))
    for path in ("/state.z", "/state.z_dot", "/state.contact_force", "/state.stick"):
        assert f'"{path}"' in text and path.split(".")[1] in fields
    assert '"topicPath": "/events"' in text
    assert json.loads(layout("/robot1/").to_json())["content"]["items"][1]["content"]["items"][1]["content"][
        "config"]["topicPath"] == "/robot1/events"
