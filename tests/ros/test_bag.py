"""deixis ros record's bags: rosbag2 (metadata.yaml, version 9) with MCAP storage, read back by rosbags from
the definitions they hold, the samples' bytes as they arrived; and the message definitions themselves."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

import json
import struct
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

from deixis.errors import InputError, OutputError
from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.bag import OUTPUT_TOPICS, TOPICS, BagRecorder, RawListener, message_definition, typestore
from deixis.ros.messages import MESSAGE_TYPES, Candidate, PointingResult
from deixis.ros.node import NodeConfig, PointingNode
from deixis.ros.tools import StringWriter, TFPublisher, play_stream
from deixis.ros.typehash import type_hash

REPO = Path(__file__).resolve().parents[2]
MSG_DIR = REPO / "ros" / "deixis_msgs" / "msg"
A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)


@pytest.mark.parametrize("idl", [PointingResult, Candidate])
def test_deixis_msgs_definitions_are_the_msg_files(idl: type) -> None:
    name = f"deixis_msgs/msg/{idl.__name__}"
    ours = get_types_from_msg(message_definition(idl), name)
    theirs = get_types_from_msg((MSG_DIR / f"{idl.__name__}.msg").read_text(), name)
    assert ours == theirs  # fields in order, types, constants and their values


def test_the_bags_type_hashes_are_the_ones_the_node_announces() -> None:
    store = typestore()
    for spec in TOPICS.values():
        assert store.hash_rihs01(spec.type_name) == type_hash(MESSAGE_TYPES[spec.type_name])


def _record(domain: int, out: Path) -> tuple[list[tuple[str, int, bytes]], float, float]:
    """Record a node answering two gestures; also listen raw. Returns what the listener took and the span."""
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}
    script = pointing_script(A, **short) + pointing_script(B, arm="left", **short)
    stream, _ = scripted_stream(script, rate=30, noise=0.002, rng=0)
    node = PointingNode(
        load_model("NI-Head-Hand"),
        Candidates.from_points(["a", "b"], np.array([A, B]), labels=["red can", "blue can"]),
        config=NodeConfig(domain=domain, tracker="deixis"),
        resolver=ResolverConfig(correction=False),
    )
    received: list[tuple[str, int, bytes]] = []
    t0 = time.time()
    with (
        BagRecorder(out, domain) as rec,
        RawListener(domain) as listener,
        node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        assert pub.wait_for_subscribers(15.0)
        assert rec.wait_for_publishers("/deixis/result", 15.0)
        assert listener.wait_for_publishers("/deixis/markers", 15.0)
        player = threading.Thread(target=play_stream, args=(stream, pub), kwargs={"speed": 4.0})
        player.start()
        deadline = time.monotonic() + 60.0
        while rec.counts["/deixis/markers"] < 2 and time.monotonic() < deadline:
            node.spin_once(0.02)
            rec.spin_once(0.0)
            received += listener.receive(0.0)
        player.join()
        end = time.monotonic() + 2.0
        while len(received) < 8 and time.monotonic() < end:
            received += listener.receive(0.1)
    return received, t0, time.time()


def test_a_recording_is_a_rosbag2_mcap_bag_rosbags_reads_from_its_own_definitions(
    domain: int, tmp_path: Path
) -> None:
    out = tmp_path / "run1"
    received, t0, t1 = _record(domain, out)
    assert sorted(p.name for p in out.iterdir()) == [".deixis-output", "metadata.yaml", "run1.mcap"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left behind

    info = YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (info["version"], info["storage_identifier"], info["relative_file_paths"]) == (
        9,
        "mcap",
        ["run1.mcap"],
    )
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert list(topics) == list(OUTPUT_TOPICS)
    for name, entry in topics.items():
        meta = entry["topic_metadata"]
        assert meta["type"] == TOPICS[name].type_name and meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == type_hash(MESSAGE_TYPES[meta["type"]])
        (qos,) = meta["offered_qos_profiles"]
        assert (qos["reliability"], qos["durability"], qos["history"], qos["depth"]) == (
            "reliable",
            "volatile",
            "keep_last",
            10,
        )
    counts = {name: entry["message_count"] for name, entry in topics.items()}
    assert counts == {
        "/deixis/result": 2,
        "/deixis/target": 2,
        "/deixis/markers": 2,
        "/deixis/resolution": 2,
        "/deixis/question": 0,
    }
    assert info["message_count"] == 8 and info["custom_data"] == {"recorded_by": "deixis ros record"}

    data = (out / "run1.mcap").read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    opcode, length = data[8], struct.unpack_from("<Q", data, 9)[0]
    (n,) = struct.unpack_from("<I", data, 17)
    assert (opcode, data[21 : 21 + n]) == (1, b"ros2")  # the header record's profile
    assert length > 0
    mcap = McapReader(out / "run1.mcap")
    mcap.open()
    try:
        schemas = sorted((s.name, s.encoding) for s in mcap.schemas.values())
    finally:
        mcap.close()
    assert schemas == sorted({(TOPICS[t].type_name, "ros2msg") for t in OUTPUT_TOPICS})  # one per type

    # rosbags reads it with nothing but the bag's own definitions (deixis_msgs is in no store).
    with AnyReader([out], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        results = []
        resolutions = []
        in_bag = []
        for conn, stamp_ns, raw in reader.messages():
            assert t0 * 1e9 <= stamp_ns <= t1 * 1e9  # when the recorder took it
            msg = reader.deserialize(raw, conn.msgtype)
            in_bag.append((conn.topic, bytes(raw)))
            if conn.topic == "/deixis/result":
                results.append(msg)
            elif conn.topic == "/deixis/resolution":
                resolutions.append(json.loads(msg.data))
        pointing = next(c for c in reader.connections if c.topic == "/deixis/result")
        assert "MSG: deixis_msgs/Candidate" in pointing.msgdef.data
        assert "uint8 DECISION_UNIQUE=1" in pointing.msgdef.data
    assert [(r.person, r.arm, r.target_id, r.decision) for r in results] == [
        ("1", "right", "a", PointingResult.DECISION_UNIQUE),
        ("1", "left", "b", PointingResult.DECISION_UNIQUE),
    ]
    assert [(p["arm"], p["target"]) for p in resolutions] == [("right", "a"), ("left", "b")]
    assert [c.id for c in results[0].candidates] == [c["id"] for c in resolutions[0]["candidates"]]
    # As it arrived: what a second subscriber took, byte for byte, and rosbags' CDR up to Cyclone's padding.
    assert sorted(in_bag) == sorted((t, raw) for t, _, raw in received)
    store = typestore()
    for topic, raw in in_bag:
        ref = bytes(
            store.serialize_cdr(store.deserialize_cdr(raw, TOPICS[topic].type_name), TOPICS[topic].type_name)
        )
        assert (
            raw[: len(ref)] == ref
            and len(raw) % 4 == 0
            and set(raw[len(ref) :]) <= {0}
            and len(raw) - len(ref) < 4
        )


def test_a_recording_that_fails_leaves_nothing(domain: int, tmp_path: Path) -> None:
    out = tmp_path / "bag"
    with pytest.raises(RuntimeError, match="boom"), BagRecorder(out, domain):
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_a_bag_replaces_only_a_bag_deixis_wrote(domain: int, tmp_path: Path) -> None:
    out = tmp_path / "bag"
    for _ in range(2):  # the second run replaces the first one's bag
        with BagRecorder(out, domain, ["/deixis/question"]) as rec:
            rec.spin_once(0.0)
    assert sorted(p.name for p in out.iterdir()) == [".deixis-output", "bag.mcap", "metadata.yaml"]
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"notes\.txt"):
        BagRecorder(out, domain)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        BagRecorder(tmp_path / "file", domain)


def test_bad_topics_and_use_outside_a_with_block(domain: int, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="unknown topic '/chatter'"):
        BagRecorder(tmp_path / "bag", domain, ["/chatter"])
    with pytest.raises(InputError, match="at least one topic"):
        BagRecorder(tmp_path / "bag", domain, [])
    with pytest.raises(InputError, match="not open"):
        BagRecorder(tmp_path / "bag", domain).spin_once(0.0)


def test_record_a_string_topic(domain: int, tmp_path: Path) -> None:
    out = tmp_path / "strings"
    sent: list[Any] = []

    def talker() -> None:
        with StringWriter(domain, "/deixis/request") as w:
            assert w.wait_for_subscribers(15.0)
            for text in ("which one?", '{"window": 10}'):
                w.publish(text)
                sent.append(text)
            w.wait_for_acknowledgments(5.0)

    with BagRecorder(out, domain, ["/deixis/request"]) as rec:
        thread = threading.Thread(target=talker)
        thread.start()
        deadline = time.monotonic() + 30.0
        while rec.counts["/deixis/request"] < 2 and time.monotonic() < deadline:
            rec.spin_once(0.1)
        thread.join()
    with AnyReader([out]) as reader:
        got = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()]
    assert got == sent
