"""Tests of bistable_sim.bag.schemas: finding the .msg files and building MCAP schemas."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import get_types_from_msg

from bistable_sim.bag import schemas
from bistable_sim.bag.errors import BagError

REPO = Path(__file__).resolve().parents[2]


def test_msg_dir_is_the_source_tree():
    assert schemas.msg_dir() == REPO / "msg_schemas" / "msg"


@pytest.mark.parametrize("typename", schemas.OWN_TYPES)
def test_msg_definition_is_the_file(typename):
    name = typename.rsplit("/", 1)[1]
    assert schemas.msg_definition(typename) == (REPO / "msg_schemas" / "msg" / f"{name}.msg").read_text()


def test_unknown_types_are_refused():
    with pytest.raises(BagError, match="typename must be one of"):
        schemas.msg_definition("std_msgs/msg/Float64")
    with pytest.raises(BagError, match="unknown message type"):
        schemas.mcap_schema("nope_msgs/msg/Nope")


def test_own_schema_layout():
    text = schemas.mcap_schema(schemas.SLIDER_STATE)
    parts = text.split("=" * 80 + "\n")
    assert parts[0] == schemas.msg_definition(schemas.SLIDER_STATE)
    assert [p.splitlines()[0] for p in parts[1:]] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert "int32 sec\nuint32 nanosec" in parts[2]


@pytest.mark.parametrize("typename", schemas.OWN_TYPES + schemas.STANDARD_TYPES)
def test_schemas_parse_with_rosbags_and_mcap_ros2(typename):
    text = schemas.mcap_schema(typename)
    first = text.split("=" * 80 + "\n")[0]
    parsed = get_types_from_msg(first, typename)
    assert typename in parsed
    decoders = generate_dynamic(typename, text)
    assert typename in decoders
    store = schemas.typestore()
    fields = [name for name, _ in store.fielddefs[typename][1]]
    assert [name for name, _ in parsed[typename][1]] == fields


def test_standard_schema_equals_rosbags():
    store = schemas.typestore()
    assert schemas.mcap_schema(schemas.CLOCK) == store.generate_msgdef(schemas.CLOCK, ros_version=2)[0]
    assert schemas.type_hash(schemas.FLOAT64) == store.hash_rihs01(schemas.FLOAT64)
    assert schemas.type_hash(schemas.SLIDER_STATE).startswith("RIHS01_")


def test_typestore_is_fresh_and_knows_our_types():
    first, second = schemas.typestore(), schemas.typestore()
    assert first is not second
    for name in schemas.OWN_TYPES + schemas.STANDARD_TYPES:
        assert name in first.types


def test_bag_layer_imports_without_rclpy():
    modules = sorted(f"bistable_sim.bag.{p.stem}" for p in (REPO / "bistable_sim" / "bag").glob("[!_]*.py"))
    assert {"bistable_sim.bag.cdr", "bistable_sim.bag.recorder", "bistable_sim.bag.schemas"} <= set(modules)
    code = (
        "import importlib, sys; sys.modules['rclpy'] = None; import bistable_sim.bag; "
        f"[importlib.import_module(m) for m in {modules!r}]"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=False
    )
    assert result.returncode == 0, result.stderr


def copy_msgs(folder: Path) -> Path:
    folder.mkdir(parents=True)
    for name in (f"{t.rsplit('/', 1)[1]}.msg" for t in schemas.OWN_TYPES):
        (folder / name).write_text((REPO / "msg_schemas" / "msg" / name).read_text())
    return folder


def test_msg_dir_falls_back_to_prefix_then_ament_index(tmp_path, monkeypatch):
    monkeypatch.setattr(schemas, "_source_msg_dir", lambda: tmp_path / "no_source")
    prefix = tmp_path / "prefix"
    installed = copy_msgs(prefix / "share" / "bistable_sim" / "msg_schemas")
    monkeypatch.setattr(sys, "prefix", str(prefix))
    assert schemas.msg_dir() == installed

    monkeypatch.setattr(sys, "prefix", str(tmp_path / "empty_prefix"))
    ament = tmp_path / "ament"
    marker = ament / "share" / "ament_index" / "resource_index" / "packages"
    marker.mkdir(parents=True)
    (marker / "bistable_sim_msgs").write_text("")
    interface = copy_msgs(ament / "share" / "bistable_sim_msgs" / "msg")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(ament))
    assert schemas.msg_dir() == interface

    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nothing"))
    with pytest.raises(BagError, match="message definitions not found; looked in"):
        schemas.msg_dir()
