"""
Issue 15: seeded fuzzing of analyze_bag and recover_bag with damaged bags.

Random bytes, random truncations, random byte flips and random ``metadata.yaml`` mutations,
a few hundred cases from one seed. Each damaged bag goes through ``analyze_bag --json``
(and, when it is cut or corrupt, through ``recover_bag`` and the analysis of the result).
Never a traceback: every outcome is exit code 0 with JSON, or 1 with one ``error:`` line.
Never a converged result that disagrees with the intact bag: a segment reported converged
on damaged data has the intact segment's attractor, period and orbit.
"""

from __future__ import annotations

import io
import json
import shutil
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
import yaml

from bistable_sim.cli import analyze_bag, recover_bag
from bistable_sim.core.attractors import Attractor
from bistable_sim.sim.headless import run_to_bag
from bistable_sim.sim.runtime import Action, Simulation

SEED = 20261215
CASES = 240
NOT_CONVERGED = str(Attractor.NOT_CONVERGED)
S = 1_000_000_000


@pytest.fixture(scope="module")
def intact(tmp_path_factory):
    sim = Simulation({"belt_speed": 0.1, "z0": 0.1, "sample_rate": 200.0},
                     actions=[Action(t_ns=20 * S, name="belt_speed", value=0.33)], end_ns=40 * S)
    bag = tmp_path_factory.mktemp("fuzz") / "run"
    run_to_bag(sim, bag)
    code, out, err = _call(analyze_bag.main, [str(bag), "--json", "--no-model"])
    assert code == 0 and err == "", err
    segments = json.loads(out)["segments"]
    assert [s["attractor"] for s in segments] == [str(Attractor.STICK_SLIP_ORBIT)] * 2
    return bag, segments


def _call(main, argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)  # an exception here is the traceback the test forbids
    return code, out.getvalue(), err.getvalue()


def _check_outcome(code: int, out: str, err: str, intact_segments: list[dict], label: str) -> dict | None:
    assert "Traceback" not in err, f"{label}: {err}"
    if code != 0:
        assert code == 1, f"{label}: exit {code}: {err}"
        lines = err.strip().splitlines()
        assert lines and lines[-1].startswith("error: "), f"{label}: {err!r}"
        return None
    data = json.loads(out)
    for seg in data["segments"]:
        if seg["attractor"] == NOT_CONVERGED:
            continue
        same = [s for s in intact_segments if s["belt_speed"] == seg["belt_speed"]
                and s["t_start_ns"] <= seg["t_end_ns"] and seg["t_start_ns"] <= s["t_end_ns"]]
        assert same, f"{label}: converged segment {seg['index']} has no intact counterpart"
        ref = same[0]
        assert seg["attractor"] == ref["attractor"], f"{label}: {seg['attractor']} vs {ref['attractor']}"
        for key, tol in (("period", 1e-8), ("z_min", 1e-5), ("z_max", 1e-5), ("stick_fraction", 1e-6)):
            if ref[key] is None:
                continue
            assert seg[key] is not None and abs(seg[key] - ref[key]) <= tol * max(1.0, abs(ref[key])), \
                f"{label}: {key} {seg[key]} vs intact {ref[key]} ({seg['reason']})"
    return data


def _mutate_yaml(rng: np.random.Generator, text: str) -> str:
    doc = yaml.safe_load(text)
    info = doc["rosbag2_bagfile_information"]
    junk = rng.choice(np.array(["abc", "5", "-1", "[]", "{}", "null", "1e400", "'oops'", "[1, 2]"], dtype=object))
    value = yaml.safe_load(str(junk))
    keys = ["version", "storage_identifier", "duration", "starting_time", "message_count",
            "topics_with_message_count", "relative_file_paths", "files", "custom_data", "ros_distro"]
    choice = int(rng.integers(0, 6))
    if choice == 0:
        info.pop(str(rng.choice(keys)), None)
    elif choice == 1:
        info[str(rng.choice(keys))] = value
    elif choice == 2 and info.get("custom_data"):
        custom = info["custom_data"]
        name = str(rng.choice(sorted(custom)))
        custom[name] = value if rng.random() < 0.5 else str(custom[name])[: int(rng.integers(0, 40))]
    elif choice == 3 and info.get("topics_with_message_count"):
        entry = info["topics_with_message_count"][int(rng.integers(0, len(info["topics_with_message_count"])))]
        if rng.random() < 0.5:
            entry["message_count"] = value
        else:
            entry["topic_metadata"][str(rng.choice(["name", "type", "serialization_format"]))] = value
    elif choice == 4:
        return text[: int(rng.integers(0, len(text)))]
    else:
        return yaml.safe_dump(value)
    return yaml.safe_dump(doc, sort_keys=False)


def test_fuzzed_bags_never_crash_and_never_mislead(intact, tmp_path):
    bag, intact_segments = intact
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    meta = (bag / "metadata.yaml").read_text()
    rng = np.random.default_rng(SEED)
    outcomes: dict[str, int] = {}
    for case in range(CASES):
        kind = ("truncate", "flip", "random", "yaml", "yaml+truncate")[case % 5]
        work = tmp_path / f"case{case}" / "run"
        work.mkdir(parents=True)
        damaged, text = data, meta
        if kind in ("truncate", "yaml+truncate"):
            damaged = data[: int(rng.integers(0, len(data)))]
        elif kind == "flip":
            buf = bytearray(data)
            for pos in rng.integers(0, len(buf), int(rng.integers(1, 8))):
                buf[pos] ^= int(rng.integers(1, 256))
            damaged = bytes(buf)
        elif kind == "random":
            damaged = rng.bytes(int(rng.integers(0, 4096)))
            if rng.random() < 0.5:
                damaged = data[:8] + damaged  # the magic, then garbage
        if kind.startswith("yaml"):
            text = _mutate_yaml(rng, meta)
        (work / mcap.name).write_bytes(damaged)
        if rng.random() < 0.9:
            (work / "metadata.yaml").write_text(text)
        label = f"case {case} ({kind})"
        code, out, err = _call(analyze_bag.main, [str(work), "--json", "--no-model"])
        result = _check_outcome(code, out, err, intact_segments, label)
        outcomes[f"{kind}:{'ok' if result else 'error'}"] = outcomes.get(f"{kind}:{'ok' if result else 'error'}", 0) + 1
        if result is None:
            dst = work.parent / "recovered"
            code, out, err = _call(recover_bag.main, [str(work), "-o", str(dst), "--json"])
            assert "Traceback" not in err and code in (0, 1), f"{label} recover: {code} {err}"
            if code == 1:
                assert err.startswith("error: ") and not dst.exists(), f"{label} recover: {err}"
                continue
            code, out, err = _call(analyze_bag.main, [str(dst), "--json", "--no-model"])
            _check_outcome(code, out, err, intact_segments, f"{label} recovered")
        shutil.rmtree(work.parent)
    # The damage was real: some cases fail to open, some still analyse.
    assert sum(v for k, v in outcomes.items() if k.endswith(":error")) > 20, outcomes
    assert sum(v for k, v in outcomes.items() if k.endswith(":ok")) > 20, outcomes

