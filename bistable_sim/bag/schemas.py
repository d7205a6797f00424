"""
Message definitions of bistable_sim's bag payloads, from ``msg_schemas/msg/*.msg``.

The ``.msg`` files are the single source of truth. This module finds them, turns them into
the ROS 2 MCAP schema text (encoding ``ros2msg``) and teaches a rosbags typestore our types,
with no ROS build and no rclpy.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from functools import cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from bistable_sim.bag.errors import BagError

PACKAGE = "bistable_sim_msgs"
SLIDER_STATE = "bistable_sim_msgs/msg/SliderState"
STICK_SLIP_EVENT = "bistable_sim_msgs/msg/StickSlipEvent"
RUN_PARAMETERS = "bistable_sim_msgs/msg/RunParameters"
OWN_TYPES = (SLIDER_STATE, STICK_SLIP_EVENT, RUN_PARAMETERS)
FLOAT64 = "std_msgs/msg/Float64"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK = "rosgraph_msgs/msg/Clock"
STANDARD_TYPES = (FLOAT64, DIAGNOSTIC_ARRAY, CLOCK)

SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
_SEPARATOR = "=" * 80


def _source_msg_dir() -> Path:
    return Path(__file__).resolve().parent.parent.parent / "msg_schemas" / "msg"


def _candidate_dirs() -> Iterator[Path]:
    yield _source_msg_dir()
    yield Path(sys.prefix) / "share" / "bistable_sim" / "msg_schemas"
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return
    for package, sub in (("bistable_sim", "msg_schemas"), (PACKAGE, "msg")):
        try:
            yield Path(get_package_share_directory(package)) / sub
        except (LookupError, OSError, ValueError):
            continue


def msg_dir() -> Path:
    """
    Find the folder holding our ``.msg`` files (``SliderState``, ``StickSlipEvent``, ``RunParameters``).

    Looked for, in order: the source tree's ``msg_schemas/msg`` next to the ``bistable_sim``
    package (an editable install or a checkout), ``<sys.prefix>/share/bistable_sim/msg_schemas``
    (where ``setup.py`` installs them), then the ament index (``bistable_sim``'s share folder,
    then the interface package ``bistable_sim_msgs``'s), if ``ament_index_python`` is there.
    """
    tried = []
    for folder in _candidate_dirs():
        tried.append(folder)
        if all((folder / f"{name.rsplit('/', 1)[1]}.msg").is_file() for name in OWN_TYPES):
            return folder
    raise BagError(f"message definitions not found; looked in {', '.join(str(d) for d in tried)}")


def _check_own(typename: str) -> str:
    if typename not in OWN_TYPES:
        raise BagError(f"typename must be one of {', '.join(OWN_TYPES)}, got {typename!r}")
    return typename.rsplit("/", 1)[1]


@cache
def _read_definition(typename: str) -> str:
    return (msg_dir() / f"{_check_own(typename)}.msg").read_text(encoding="utf-8")


def msg_definition(typename: str) -> str:
    """Return the ``.msg`` text of one of our types, e.g. ``bistable_sim_msgs/msg/SliderState``."""
    _check_own(typename)
    return _read_definition(typename)


@cache
def _own_types() -> dict:
    types: dict = {}
    for name in OWN_TYPES:
        types.update(get_types_from_msg(msg_definition(name), name))
    return types


def _store_choice() -> Stores:
    kilted = getattr(Stores, "ROS2_KILTED", None)
    if kilted is not None:
        return kilted
    ros2 = [s for s in Stores if s.name.startswith("ROS2_")]
    return ros2[-1]


def typestore() -> Typestore:
    """
    Return a new rosbags typestore (ROS 2 Kilted) that also knows our two message types.

    A fresh store each call (about 70 ms), so callers may register more types into it; the
    parsed ``.msg`` files are cached.
    """
    store = get_typestore(_store_choice())
    store.register(_own_types())
    return store


@cache
def shared_typestore() -> Typestore:
    """Return one process-wide ``typestore()`` for reading and serialising; never register types into it."""
    return typestore()


def mcap_schema(typename: str) -> str:
    """
    Return the ROS 2 MCAP schema text (``ros2msg``) of ``typename``.

    That is the type's ``.msg`` text, then for each nested type a line of 80 ``=``, a line
    ``MSG: pkg/Type`` and that type's text, as rosbag2 writes it. Our own types keep their
    ``.msg`` file text, comments included; nested and standard types come from rosbags'
    ``generate_msgdef``.
    """
    store = shared_typestore()
    if typename not in store.types:
        raise BagError(f"unknown message type {typename!r}: not ours and not in the ROS 2 typestore")
    generated, _ = store.generate_msgdef(typename, ros_version=2)
    if typename not in OWN_TYPES:
        return generated
    text = msg_definition(typename)
    if not text.endswith("\n"):
        text += "\n"
    _, sep, nested = generated.partition(_SEPARATOR + "\n")
    return text + sep + nested


def type_hash(typename: str) -> str:
    """Return the ROS 2 type description hash (``RIHS01_...``) of ``typename``, as rosbag2 stores it."""
    store = shared_typestore()
    if typename not in store.types:
        raise BagError(f"unknown message type {typename!r}: not ours and not in the ROS 2 typestore")
    return store.hash_rihs01(typename)
