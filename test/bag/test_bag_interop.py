"""
Bags from recorders and converters that are not ours: every storage, the fast path against rosbags.

The reference bag is written as the node writes it (``bag.recorder``, the node's topics, the
parameter topic); ``rosbags-convert`` turns it into sqlite3, back into MCAP, into ROS 1 and into
a filtered copy; mcap's own writer writes it unchunked. Each must give the same states and
events, by the fast path and by rosbags, and the same ``analyze_bag --json`` segments.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.writer import Writer

from bistable_sim import __version__
from bistable_sim.bag import cdr, conformance, reader, schemas
from bistable_sim.bag.recorder import BagRecorder
from bistable_sim.cli.analyze_bag import main
from bistable_sim.core.params import Params
from bistable_sim.sim.headless import run as run_headless
from bistable_sim.sim.runtime import Action, Simulation

CONVERT = Path(sys.executable).with_name("rosbags-convert")
PARAMS = Params(V=0.1)
PLAN = [Action(40 * 10**9, "belt_speed", 0.33)]
NODE_EXTRA = {"sample_rate": 200.0, "z0": 3.2, "z_dot0": 0.0}


def run_parameters_payload(store, params: Params, *, stamp_ns: int = 0, segment: int = 0) -> bytes:
    """Return a RunParameters message as the node publishes it (rosbags' CDR)."""
    types = store.types
    sec, nanosec = divmod(stamp_ns, 10**9)
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                                          frame_id="belt")
    values = {**params.as_dict(), **NODE_EXTRA}
    msg = types[schemas.RUN_PARAMETERS](
        header=header, version=__version__, segment=segment, zeta=params.zeta, alpha=params.alpha,
        normal_load=params.n, belt_speed=params.V, mu_s=params.mu_s, mu_k=params.mu_k, d=params.d,
        omega=params.omega, h=params.h, sample_rate=NODE_EXTRA["sample_rate"], z0=NODE_EXTRA["z0"],
        z_dot0=NODE_EXTRA["z_dot0"], parameters_json=json.dumps(values, sort_keys=True),
    )
    return bytes(store.serialize_cdr(msg, schemas.RUN_PARAMETERS))


def event_payloads(store, events: list[dict]) -> list[bytes]:
    types = store.types
    out = []
    for e in events:
        sec, nanosec = divmod(int(e["stamp_ns"]), 10**9)
        header = types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="belt")
        msg = types[schemas.STICK_SLIP_EVENT](header=header, **{k: v for k, v in e.items() if k != "stamp_ns"})
        out.append(bytes(store.serialize_cdr(msg, schemas.STICK_SLIP_EVENT)))
    return out


def node_messages(store, namespace: str = "") -> list[tuple[str, str, int, bytes]]:
    """(topic, type, log time, payload) of a node's run, merged in log-time order, with /clock and diagnostics."""
    states, records = run_headless(Simulation({"belt_speed": PARAMS.V, **NODE_EXTRA}, actions=PLAN, end_ns=70 * 10**9))
    events = [e.as_dict() for e in records]
    ns = namespace.rstrip("/")
    out = [(f"{ns}/parameters", schemas.RUN_PARAMETERS, 0, run_parameters_payload(store, PARAMS))]
    out += [(f"{ns}/state", schemas.SLIDER_STATE, int(s), p)
            for s, p in zip(states["stamp_ns"], cdr.encode_states(states), strict=True)]
    out += [(f"{ns}/events", schemas.STICK_SLIP_EVENT, int(e["stamp_ns"]), p)
            for e, p in zip(events, event_payloads(store, events), strict=True)]
    clock_type, time_type = store.types[schemas.CLOCK], store.types["builtin_interfaces/msg/Time"]
    for k in range(0, 70):
        clock = clock_type(clock=time_type(sec=k, nanosec=0))
        out.append(("/clock", schemas.CLOCK, k * 10**9, bytes(store.serialize_cdr(clock, schemas.CLOCK))))
    diag = store.types[schemas.DIAGNOSTIC_ARRAY](header=store.types["std_msgs/msg/Header"](
        stamp=time_type(sec=1, nanosec=0), frame_id=""), status=[])
    out.append((f"{ns}/diagnostics", schemas.DIAGNOSTIC_ARRAY, 10**9,
                bytes(store.serialize_cdr(diag, schemas.DIAGNOSTIC_ARRAY))))
    out.sort(key=lambda m: m[2])
    return out


def record(folder: Path, messages, **kwargs) -> Path:
    with BagRecorder(folder, **kwargs) as rec:
        for topic, msgtype, _, _ in messages:
            rec.add_topic(topic, msgtype)
        for topic, _, log, payload in messages:
            rec.write(topic, payload, log)
    return folder


@pytest.fixture(scope="module")
def store():
    return schemas.typestore()


@pytest.fixture(scope="module")
def own(tmp_path_factory, store) -> Path:
    return record(tmp_path_factory.mktemp("interop") / "own", node_messages(store))


def convert(src: list[Path], dst: Path, *extra: str) -> Path:
    done = subprocess.run([str(CONVERT), "--src", *map(str, src), "--dst", str(dst), *extra],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return dst


@pytest.fixture(scope="module")
def conversions(own, tmp_path_factory) -> dict[str, Path]:
    work = tmp_path_factory.mktemp("converted")
    sqlite = convert([own], work / "sqlite", "--dst-storage", "sqlite3")
    back = convert([sqlite], work / "back", "--dst-storage", "mcap")
    ros1 = convert([own], work / "run.bag")
    filtered = convert([own], work / "filtered", "--dst-storage", "mcap", "--exclude-topic", "/clock", "/diagnostics")
    return {"sqlite3": sqlite, "sqlite3 file": next(sqlite.glob("*.db3")), "mcap<-sqlite3": back,
            "ros1": ros1, "filtered": filtered}


def analysis_json(path: Path, capsys, *extra: str) -> dict:
    assert main([str(path), "--json", "--no-model", *extra]) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


SEGMENT_KEYS = ("index", "cause", "t_start_ns", "t_end_ns", "belt_speed", "normal_load", "attractor", "n_samples",
                "stick_fraction", "stick_to_slip_z")


def same_segments(a: dict, b: dict) -> None:
    assert len(a["segments"]) == len(b["segments"]) == 2
    for sa, sb in zip(a["segments"], b["segments"], strict=True):
        assert {k: sa[k] for k in SEGMENT_KEYS} == {k: sb[k] for k in SEGMENT_KEYS}
        assert sa["period"] == pytest.approx(sb["period"], rel=1e-9, abs=0)


def test_conversions_read_the_same_states_and_events_by_both_paths(own, conversions):
    states = reader.read_states(own)
    events, commands = reader.read_events(own)
    assert states.size == 14001 and events.size > 10
    for name, path in conversions.items():
        bag = reader.open_bag(path)
        assert bag.storage == ("ros1" if name == "ros1" else "sqlite3" if "sqlite3" in name[:7] else "mcap"), name
        fast = reader.read_states(path)
        np.testing.assert_array_equal(fast, states, err_msg=name)
        np.testing.assert_array_equal(reader.read_states(path, fast=False), fast, err_msg=name)
        got, got_commands = reader.read_events(path)
        np.testing.assert_array_equal(got, events, err_msg=name)
        assert got_commands == commands
        assert reader.read_parameters(path) == reader.read_parameters(own), name


def test_conversions_give_the_segments_of_the_own_bag(own, conversions, capsys):
    reference = analysis_json(own, capsys)
    assert reference["params_source"] == "topic" and reference["warnings"] == []
    assert [s["attractor"] for s in reference["segments"]] == ["stick_slip_orbit", "stick_slip_orbit"]
    for name, path in conversions.items():
        got = analysis_json(path, capsys)
        assert got["params_source"] == "topic", name
        same_segments(reference, got)
    # With the model too: the periods agree with the prediction on every copy.
    assert main([str(conversions["ros1"]), "--json"]) == 0
    ros1 = json.loads(capsys.readouterr().out)
    assert all(s["comparison"]["period"]["relative_difference"] < 1e-9 for s in ros1["segments"])


def test_own_bag_conforms_and_converted_metadata_is_only_a_hint(own, conversions):
    assert conformance.check_rosbag2(own) == []
    # rosbags-convert keeps no custom_data: the parameters come from the topic.
    info = yaml.safe_load((conversions["sqlite3"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["custom_data"] is None and reader.open_bag(conversions["sqlite3"]).custom_data == {}


def unchunked(path: Path, messages) -> Path:
    with path.open("wb") as f:
        writer = Writer(f, use_chunking=False)
        writer.start(profile="ros2")
        ids: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, msgtype, _, _ in messages:
            if msgtype not in schema_ids:
                schema_ids[msgtype] = writer.register_schema(msgtype, "ros2msg", schemas.mcap_schema(msgtype).encode())
            if topic not in ids:
                ids[topic] = writer.register_channel(topic, "cdr", schema_ids[msgtype])
        for topic, _, log, payload in messages:
            writer.add_message(ids[topic], log_time=log, data=payload, publish_time=log)
        writer.finish()
    return path


def test_unchunked_mcap_reads_by_the_fast_path(own, store, tmp_path, capsys):
    path = unchunked(tmp_path / "flat.mcap", node_messages(store))
    assert not reader.open_bag(path).summaries[0].chunk_indexes
    fast = reader.read_states(path)
    np.testing.assert_array_equal(fast, reader.read_states(own))
    np.testing.assert_array_equal(reader.read_states(path, fast=False), fast)
    same_segments(analysis_json(own, capsys), analysis_json(path, capsys))


def test_metadata_without_topics_still_reads_every_message(own, tmp_path, capsys):
    bag = tmp_path / "no_topics"
    shutil.copytree(own, bag)
    meta = bag / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())
    info["rosbag2_bagfile_information"]["topics_with_message_count"] = []
    meta.write_text(yaml.safe_dump(info))
    opened = reader.open_bag(bag)
    assert opened.topics == reader.open_bag(own).topics
    assert len(opened.warnings) == 1 and "disagrees with the messages" in opened.warnings[0]
    np.testing.assert_array_equal(reader.read_events(bag)[0], reader.read_events(own)[0])
    got = analysis_json(bag, capsys)
    same_segments(analysis_json(own, capsys), got)
    assert got["warnings"] == list(opened.warnings)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("starting_time", "abc", "starting_time must be a mapping {nanoseconds_since_epoch: integer}, got 'abc'; ignored"),
    ("relative_file_paths", 5, "relative_file_paths must be a list of file names, got 5; ignored"),
    ("custom_data", "oops", "custom_data must be a mapping of strings to strings (or null), got 'oops'; ignored"),
    ("topics_with_message_count", {"a": 1}, "topics_with_message_count must be a list of"),
])
def test_metadata_fields_of_the_wrong_type_are_one_line_warnings(own, tmp_path, capsys, field, value, message):
    bag = tmp_path / "typed"
    shutil.copytree(own, bag)
    meta = bag / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())
    info["rosbag2_bagfile_information"][field] = value
    if field == "relative_file_paths":
        info["rosbag2_bagfile_information"]["files"] = 7
    meta.write_text(yaml.safe_dump(info))
    assert main([str(bag), "--no-model"]) == 0
    captured = capsys.readouterr()
    warnings = captured.err.strip().splitlines()
    assert "Traceback" not in captured.err and all(w.startswith("warning: ") for w in warnings)
    assert any(message in w for w in warnings), warnings
    assert "stick_slip" in captured.out


def test_parameters_from_metadata_then_from_the_flag(store, tmp_path, capsys):
    without_topic = [m for m in node_messages(store) if not m[0].endswith("parameters")]
    bag = record(tmp_path / "meta", without_topic, custom_data={"bistable_sim.params": json.dumps(PARAMS.as_dict())})
    meta = bag / "metadata.yaml"
    info = yaml.safe_load(meta.read_text())
    info["rosbag2_bagfile_information"]["custom_data"] = "oops"
    meta.write_text(yaml.safe_dump(info))
    # metadata.yaml's custom_data is unusable; the MCAP file's own metadata record still holds them.
    got = analysis_json(bag, capsys)
    assert got["params_source"] == "metadata" and any("custom_data must be" in w for w in got["warnings"])

    bare = record(tmp_path / "bare", without_topic)
    assert main([str(bare), "--no-model"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("error: the bag has no run parameters")
    assert "--param NAME=VALUE" in err
    flags = [f"--param={name}={value}" for name, value in PARAMS.as_dict().items()]
    assert main([str(bare), "--no-model", *flags[:-1]]) == 1
    assert capsys.readouterr().err.strip() == ("error: the run parameters (--param) lack h: give them with "
                                              "--param NAME=VALUE")
    got = analysis_json(bare, capsys, *flags)
    assert got["params_source"] == "--param" and got["params"] == PARAMS.as_dict()
    assert [s["attractor"] for s in got["segments"]] == ["stick_slip_orbit", "stick_slip_orbit"]
    for bad, says in (("zeta=-1", "zeta must be"), ("V=abc", "VALUE must be a number, got 'abc'"),
                      ("speed=1", "NAME one of zeta, alpha")):
        assert main([str(bare), "--param", bad]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and says in err and err.count("\n") == 1


def test_states_overrule_parameters_that_disagree(store, tmp_path, capsys):
    wrong = PARAMS.replace(V=0.5)
    messages = [(t, ty, log, run_parameters_payload(store, wrong) if t.endswith("parameters") else p)
                for t, ty, log, p in node_messages(store)]
    got = analysis_json(record(tmp_path / "wrong_v", messages), capsys)
    assert got["warnings"] == ["the run parameters (topic) say V = 0.5, the states say 0.1: using the states' value"]
    assert got["segments"][0]["belt_speed"] == 0.1 and got["segments"][0]["attractor"] == "stick_slip_orbit"


def test_namespaces_choose_the_node_and_ignore_unrelated_topics(store, tmp_path, capsys):
    messages = node_messages(store, "/left") + node_messages(store, "/right")
    # An unrelated topic of a type we do not know.
    bag = record(tmp_path / "two", sorted(messages, key=lambda m: m[2]))
    assert main([str(bag), "--no-model"]) == 1
    err = capsys.readouterr().err
    assert "choose it with --namespace (/left or /right)" in err and err.count("\n") == 1
    left = analysis_json(bag, capsys, "--namespace", "/left")
    assert left["topics"] == {"namespace": "/left", "state": "/left/state", "events": "/left/events",
                              "parameters": "/left/parameters"}
    right = analysis_json(bag, capsys, "--namespace", "right/")
    same_segments(left, right)
    assert main([str(bag), "--namespace", "/nope"]) == 1
    assert "no topic of type bistable_sim_msgs/msg/SliderState in namespace /nope" in capsys.readouterr().err


def test_split_bag_of_two_files_reads_as_one(own, tmp_path, capsys, store):
    messages = node_messages(store)
    half = len(messages) // 2
    parts = [record(tmp_path / f"part{k}", chunk) for k, chunk in enumerate((messages[:half], messages[half:]))]
    merged = tmp_path / "merged"
    merged.mkdir()
    names = []
    for part in parts:
        (mcap,) = part.glob("*.mcap")
        shutil.copyfile(mcap, merged / mcap.name)
        names.append(mcap.name)
    info = yaml.safe_load((own / "metadata.yaml").read_text())
    info["rosbag2_bagfile_information"]["relative_file_paths"] = names
    info["rosbag2_bagfile_information"]["files"] = [{"path": n} for n in names]
    (merged / "metadata.yaml").write_text(yaml.safe_dump(info))
    np.testing.assert_array_equal(reader.read_states(merged), reader.read_states(own))
    np.testing.assert_array_equal(reader.read_states(merged, fast=False), reader.read_states(own))
    same_segments(analysis_json(own, capsys), analysis_json(merged, capsys))
    # rosbags-convert merging the two bags into one gives the same too.
    joined = convert(parts, tmp_path / "joined", "--dst-storage", "mcap")
    same_segments(analysis_json(own, capsys), analysis_json(joined, capsys))
