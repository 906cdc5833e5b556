"""PointingNode over a real DDS transport, in-process: TF of synthetic pointing in, JSON resolutions out.

Each test joins a random domain (100-200). Frames are published and the node spun in turn, so the
tests need no sleeps and no threads (except the one that checks :meth:`PointingNode.stop`).
"""

from __future__ import annotations

import json
import math
import struct
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.gesture.pipeline import resolve_recording
from deixis.gesture.recognizer import GestureConfig
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.dds import ros_qos, wait_matched
from deixis.ros.messages import dds_topic
from deixis.ros.node import NodeConfig, PointingNode
from deixis.ros.tools import JsonListener, StringWriter, TFPublisher, play_stream
from deixis.skeleton.stream import SkeletonStream

A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)
# The simulator puts the hand exactly on the head-hand line: score that ray uncorrected (as the
# gesture pipeline's tests do), so the intended target is the answer.
MODEL = load_model("NI-Head-Hand")
RESOLVER = ResolverConfig(correction=False)
CANDS = Candidates.from_points(["a", "b"], np.array([A, B]), labels=["red can", "blue can"])
# The keys ``deixis resolve --skeleton --json`` prints (GestureResolution.to_dict()).
KEYS = {
    "person",
    "arm",
    "onset",
    "fired",
    "end",
    "duration",
    "frames",
    "final",
    "decision",
    "target",
    "candidates",
    "probability_none",
    "question",
    "ambiguous",
    "ray",
    "config",
    "note",
}


def _stream(target: tuple[float, float, float] = A, start: float | None = None, **kw: Any) -> SkeletonStream:
    """One pointing at ``target``, stamped from ``start`` (default: now, like a live sensor)."""
    t0 = time.time() if start is None else start
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3, **kw}  # few frames: CDR in Python is slow
    stream, _ = scripted_stream(pointing_script(target, **short), rate=30, start=t0, noise=0.002, rng=0)
    return stream


def _node(domain: int, candidates: Candidates | None = CANDS, **config: Any) -> PointingNode:
    config.setdefault("tracker", "deixis")
    return PointingNode(MODEL, candidates, config=NodeConfig(domain=domain, **config), resolver=RESOLVER)


def _play(
    node: PointingNode, pub: TFPublisher, stream: SkeletonStream, *, per_joint: bool = False
) -> Iterator[tuple[float, list[dict[str, Any]]]]:
    """Publish frame by frame, spinning the node after each: yields (frame time, published)."""
    for frame in stream.frames():
        pub.publish(frame.time, frame.people, stream.frame, per_joint=per_joint)
        yield frame.time, node.spin_once(0.0)


def _connect(*ends: Any) -> None:
    """Wait until every writer among ``ends`` has a reader and every listener a writer (volatile QoS
    drops what is sent before that)."""
    for end in ends:
        if isinstance(end, JsonListener):
            assert end.wait_for_publishers(15.0)
        else:
            assert end.wait_for_subscribers(15.0)


def _received(listener: JsonListener, n: int, timeout: float = 15.0) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        out += listener.receive(0.2)
    return out


def test_a_gesture_is_resolved_while_the_arm_is_up(domain: int) -> None:
    stream = _stream()
    with JsonListener(domain) as listener, _node(domain) as node, TFPublisher(domain, names="deixis") as pub:
        _connect(listener, pub)
        published = [(t, p) for t, ps in _play(node, pub, stream) for p in ps]
        (got,) = _received(listener, 1)
    assert len(published) == 1
    t_published, payload = published[0]
    assert got == ("/deixis/resolution", payload)
    assert set(payload) == KEYS
    assert (payload["person"], payload["arm"], payload["decision"], payload["target"]) == (
        "1",
        "right",
        "unique",
        "a",
    )
    # Published at the frame that fired, Delta t_g after the onset, before the arm comes down.
    assert payload["fired"] == pytest.approx(t_published, abs=1e-5)
    assert payload["fired"] - payload["onset"] == pytest.approx(GestureConfig().hold_time, abs=0.05)
    assert payload["end"] == payload["fired"]
    assert node.stats["frames"] == len(stream) and node.stats["resolutions"] == 1
    assert node.frame == "world"


def test_the_node_scores_clouds_with_the_compiled_kernel(domain: int) -> None:
    """A long-running node loads the numba resolver at start; one-shot commands keep the numpy path.

    In a process of its own: in this one, other tests have loaded numba already.
    """
    import subprocess
    import sys

    code = f"""
import sys
from deixis.model import kernel, load_model
from deixis.ros.node import NodeConfig, PointingNode
before = kernel.backend_for(kernel.NUMPY_MAX_POINTS)
with PointingNode(load_model("NI-Head-Hand"), None, config=NodeConfig(domain={domain})):
    print(before, kernel.backend_for(kernel.NUMPY_MAX_POINTS))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["numpy", "numba"]


def test_final_trigger_publishes_what_resolve_skeleton_prints(domain: int) -> None:
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}
    script = (
        pointing_script(A, **short) + [Segment("move", 0.4)] + pointing_script(B, arm="left", **short)[2:]
    )
    stream, _ = scripted_stream(script, rate=30, start=time.time(), noise=0.002, rng=1)
    expected = [r.to_dict() for r in resolve_recording(stream, MODEL, CANDS, config=RESOLVER)]
    with (
        JsonListener(domain) as listener,
        _node(domain, trigger="final") as node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        _connect(listener, pub)
        published = [p for _, ps in _play(node, pub, stream) for p in ps]
        published += node.flush()
        got = [p for _, p in _received(listener, 2)]
    assert [(p["arm"], p["target"]) for p in published] == [("right", "a"), ("left", "b")]
    assert got == published
    assert len(published) == len(expected)
    for ours, ref in zip(published, expected, strict=True):
        assert set(ours) == set(ref)
        for key in ("onset", "fired", "end", "duration"):
            assert ours[key] == pytest.approx(ref[key], abs=2e-6)  # stamps travel as integer ns
        for key in (
            "person",
            "arm",
            "frames",
            "decision",
            "target",
            "question",
            "ambiguous",
            "config",
            "note",
        ):
            assert ours[key] == ref[key]
        for c_ours, c_ref in zip(ours["candidates"], ref["candidates"], strict=True):
            assert c_ours["id"] == c_ref["id"]
            assert c_ours["distance"] == pytest.approx(c_ref["distance"], abs=1e-5)


def test_openni_tracker_style_tf_one_joint_per_message(domain: int) -> None:
    # openni_tracker: NITE's mirrored names (left_hand_1 is the right hand), one transform per message.
    stream = _stream().transformed(np.eye(3), frame="openni_depth_frame")
    with _node(domain, tracker="openni") as node, TFPublisher(domain) as pub:
        _connect(pub)
        published = [p for _, ps in _play(node, pub, stream, per_joint=True) for p in ps]
    assert [(p["person"], p["arm"], p["target"]) for p in published] == [("1", "right", "a")]
    assert node.frame == "openni_depth_frame"
    # The simulator's joints that openni_tracker has too: head, neck, shoulders, elbows, hands, hips, knees.
    assert node.stats["tf_messages"] == node.stats["transforms"] == 12 * len(stream)
    assert node.stats["frames"] == len(stream) and node.stats["late_frames"] == 0


def test_someone_at_rest_beside_the_pointing_person(domain: int) -> None:
    a = _stream()
    rest, _ = scripted_stream([Segment("rest", a.duration)], rate=30, start=a.start + 0.005, person_id="2")
    both = SkeletonStream((a.tracks[0], rest.tracks[0]), frame="world")
    with _node(domain) as node, TFPublisher(domain, names="deixis") as pub:
        _connect(pub)
        published = [p for _, ps in _play(node, pub, both) for p in ps]
    assert [(p["person"], p["target"]) for p in published] == [("1", "a")]


def test_ambiguous_pointing_asks_a_question(domain: int) -> None:
    near = Candidates.from_points(
        ["a", "a2"], np.array([A, np.add(A, (0.0, 0.03, 0.0))]), ["red can", "blue can"]
    )
    resolver = ResolverConfig(correction=False, rule="threshold")
    topics = ["/deixis/resolution", "/deixis/question"]
    cfg = NodeConfig(domain=domain, tracker="deixis")
    with (
        JsonListener(domain, topics) as listener,
        PointingNode(MODEL, near, config=cfg, resolver=resolver) as node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        _connect(listener, pub)
        published = [p for _, ps in _play(node, pub, _stream()) for p in ps]
        got = dict(_received(listener, 2))
    (payload,) = published
    assert payload["decision"] == "ambiguous" and payload["question"]
    assert got["/deixis/question"] == {"data": payload["question"]}
    assert got["/deixis/resolution"]["question"] == payload["question"]


def test_request_mode_answers_only_inside_the_window(domain: int) -> None:
    stream = _stream()
    cfg = {"listen": "request"}
    with (
        _node(domain, **cfg) as node,
        TFPublisher(domain, names="deixis") as pub,
        StringWriter(domain, "/deixis/request") as req,
    ):
        _connect(pub, req)
        # No request yet: the gesture is seen but not answered.
        assert [p for _, ps in _play(node, pub, stream) for p in ps] == []
        assert node.stats["gestures"] == 1 and node.stats["ignored_gestures"] == 1
        # A request, then the same pointing again (stamped later): answered once, tagged.
        req.publish('{"id": 7}')
        assert node.spin_once(1.0) == [] and node.window_open
        again = _stream(start=stream.end + 0.5)
        published = [p for _, ps in _play(node, pub, again) for p in ps]
    assert [(p["target"], p["request"]) for p in published] == [("a", '{"id": 7}')]
    assert not node.window_open and node.stats["requests"] == 1


def test_a_request_window_that_expires_says_none(domain: int) -> None:
    with (
        JsonListener(domain) as listener,
        _node(domain, listen="request") as node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        _connect(listener, pub)
        rest, _ = scripted_stream([Segment("rest", 0.5)], rate=30, start=time.time())
        list(_play(node, pub, rest))
        node.request(json.dumps({"window": 0.2}))
        deadline = time.monotonic() + 15.0
        published: list[dict[str, Any]] = []
        while not published and time.monotonic() < deadline:
            published += node.spin_once(0.1)
        (got,) = _received(listener, 1)
    (payload,) = published
    assert payload["decision"] == "none" and payload["person"] is None
    assert "within 0.2 s" in payload["note"] and payload["request"] == '{"window": 0.2}'
    assert got[1] == payload and node.stats["timeouts"] == 1


def test_objects_topic_replaces_the_candidates(domain: int) -> None:
    with (
        _node(domain, candidates=None) as node,
        TFPublisher(domain, names="deixis") as pub,
        StringWriter(domain, "/deixis/objects") as objects,
    ):
        _connect(pub, objects)
        # Without candidates a gesture still gets an answer: none, with a note.
        stream = _stream()
        (first,) = [p for _, ps in _play(node, pub, stream) for p in ps]
        assert first["decision"] == "none" and "no candidates" in first["note"]
        objects.publish("this is not JSON")
        objects.publish(
            {"frame_id": "world", "objects": [{"id": "can", "points": [A, np.add(A, 0.02).tolist()]}]}
        )
        deadline = time.monotonic() + 15.0
        while node.stats["objects_updates"] == 0 and time.monotonic() < deadline:
            node.spin_once(0.1)
        assert node.candidates is not None and node.candidates.ids == ("can",)
        assert node.stats["bad_messages"] == 1 and "invalid JSON" in node.errors[-1]
        (second,) = [p for _, ps in _play(node, pub, _stream(start=stream.end + 0.5)) for p in ps]
    assert (second["decision"], second["target"]) == ("unique", "can")


def test_late_and_foreign_transforms_are_skipped(domain: int) -> None:
    stream = _stream()
    frames = list(stream.frames())
    with _node(domain) as node, TFPublisher(domain, names="deixis") as pub:
        _connect(pub)
        pub.publish(frames[5].time, frames[5].people, "world")
        node.spin_once(0.2)
        pub.publish(frames[4].time, frames[4].people, "world")  # older than the last frame
        pub.publish(frames[6].time, frames[6].people, "some_other_camera")
        node.spin_once(0.2)
        node.spin_once(0.2)
    assert node.stats["frames"] == 1 and node.stats["late_frames"] == 1
    assert node.stats["other_parent"] == len(frames[6].people["1"].joints)


def test_spin_stops_from_another_thread_and_close_is_clean(domain: int) -> None:
    node = _node(domain)
    with JsonListener(domain) as listener:
        assert listener.wait_for_publishers(15.0)
        timer = threading.Timer(0.2, node.stop)
        timer.start()
        t0 = time.monotonic()
        assert node.spin(None) == 0
        assert time.monotonic() - t0 < 5.0
        timer.join()
        node.stop()  # a stop before spin ends that spin at once; the next one runs
        assert node.spin(5.0) == 0
        t0 = time.monotonic()
        node.spin(0.2)
        assert time.monotonic() - t0 >= 0.15
        node.close()
        node.close()
        with pytest.raises(InputError, match="closed"):
            node.spin_once(0.0)
        # The node left the domain: its resolution writer is gone.
        deadline = time.monotonic() + 15.0
        while listener.matched()["/deixis/resolution"] and time.monotonic() < deadline:
            listener.receive(0.05)
        assert listener.matched() == {"/deixis/resolution": 0}


def test_replay_keeps_only_stamps_ros_can_carry(domain: int) -> None:
    stream, _ = scripted_stream(pointing_script(A), rate=30)  # starts at 0 s: "no stamp" to ROS
    with TFPublisher(domain) as pub, pytest.raises(InputError, match="zero stamp"):
        play_stream(stream, pub, restamp=False)
    with TFPublisher(domain) as pub, pytest.raises(InputError, match="speed"):
        play_stream(stream, pub, speed=0.0)


def test_final_trigger_answers_after_the_person_leaves(domain: int) -> None:
    # No frame follows the hold's end by 1.4 s: the node lets its clock run on while TF is silent.
    stream = _stream(after=0.2)
    with _node(domain, trigger="final") as node, TFPublisher(domain, names="deixis") as pub:
        _connect(pub)
        published = [p for _, ps in _play(node, pub, stream) for p in ps]
        assert published == []
        deadline = time.monotonic() + 15.0
        while not published and time.monotonic() < deadline:
            published += node.spin_once(0.1)
    assert [(p["arm"], p["target"]) for p in published] == [("right", "a")]
    assert published[0]["end"] - published[0]["onset"] > 0.8  # fused over the whole hold


def test_an_answer_closes_the_question_and_teaches_a_learning_model(domain: int) -> None:
    near = Candidates.from_points(
        ["a", "a2"], np.array([A, np.add(A, (0.0, 0.03, 0.0))]), ["red can", "blue can"]
    )
    resolver = ResolverConfig(correction=False, rule="threshold")
    cfg = NodeConfig(domain=domain, tracker="deixis")
    with (
        JsonListener(domain, "/deixis/resolution") as listener,
        PointingNode(MODEL, near, config=cfg, resolver=resolver) as node,
        TFPublisher(domain, names="deixis") as pub,
        StringWriter(domain, "/deixis/answer") as answers,
    ):
        _connect(listener, pub, answers)
        (asked,) = [p for _, ps in _play(node, pub, _stream()) for p in ps]
        assert asked["decision"] == "ambiguous"
        answers.publish("a2")
        got: list[dict[str, Any]] = []
        deadline = time.monotonic() + 15.0
        while not got and time.monotonic() < deadline:
            got = node.spin_once(0.1)
        (answered,) = got
        assert answered["decision"] == "unique" and answered["target"] == "a2"
        assert answered["answered"] is True
        assert answered["adapted"] is False  # the paper's model does not learn
        assert answered["question"] == asked["question"]
        # A second answer has no question to go with; an unknown id is refused.
        assert node.answer("a") == [] and "no question is waiting" in node.errors[-1]
        assert node.stats["answers"] == 1


# -- no message stops the node (issue 8); each class is also tested on the session, without DDS -------


def _raw_writer(
    domain: int, topic: str, idl_type: Any, depth: int, *, transient_local: bool = False
) -> tuple[Any, Any]:
    """A participant and a writer of ``idl_type`` on ``topic``: a foreign node's publisher."""
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    participant = DomainParticipant(domain)
    qos = ros_qos(depth, transient_local=transient_local)
    writer = DataWriter(participant, Topic(participant, dds_topic(topic), idl_type, qos=qos), qos=qos)
    assert wait_matched(
        writer, lambda: int(writer.get_publication_matched_status().current_count), participant, 15.0
    )
    return participant, writer


def _write_bytes(writer: Any, idl_type: Any, cdr: bytes) -> None:
    """Write ``cdr`` as the sample's serialised form, whatever it holds (cyclonedds sends what
    ``serialize`` returns)."""
    sample = idl_type()
    sample.serialize = lambda use_version_2=None: cdr
    writer.write(sample)


def _cdr_string(data: bytes) -> bytes:
    """``std_msgs/String`` as plain little-endian CDR, with ``data`` taken as its bytes."""
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data) + 1) + data + b"\x00"


def test_no_message_stops_the_node(domain: int) -> None:
    from deixis.ros.messages import Header, String, TFMessage, TransformStamped

    stream = _stream()
    early = next(iter(_stream(start=stream.start - 5.0).frames()))
    deep = "[" * 100_000 + "]" * 100_000
    huge = "1" + "0" * 400
    warnings: list[str] = []

    def on_publish(role: str, payload: Any) -> None:
        if role == "error":
            warnings.append(payload)

    cfg = NodeConfig(domain=domain, tracker="deixis", max_objects_bytes=300_000)
    with (
        PointingNode(MODEL, CANDS, config=cfg, resolver=RESOLVER, on_publish=on_publish) as node,
        TFPublisher(domain, names="deixis") as pub,
        StringWriter(domain, "/deixis/objects") as objects,
        StringWriter(domain, "/deixis/request") as request,
        StringWriter(domain, "/deixis/answer") as answer,
    ):
        _connect(pub, objects, request, answer)
        raw = {
            role: _raw_writer(domain, f"/deixis/{role}", String, 10)
            for role in ("objects", "request", "answer")
        }
        _, raw_tf = _raw_writer(domain, "/tf", TFMessage, 100)
        _, raw_static = _raw_writer(domain, "/tf_static", TFMessage, 1, transient_local=True)

        def until(done: Callable[[], bool]) -> None:
            deadline = time.monotonic() + 15.0
            while not done() and time.monotonic() < deadline:
                node.spin_once(0.1)
            assert done(), (node.stats, node.rejected)

        # A static transform of the robot with a NaN in it, and a good one.
        bad_static = TransformStamped(Header(frame_id="base_link"), "camera_link")
        bad_static.transform.translation.x = math.nan
        good_static = TransformStamped(Header(frame_id="base_link"), "laser")
        raw_static.write(TFMessage(transforms=[bad_static, good_static]))
        until(lambda: node.stats["tf_static_messages"] == 1)
        assert node.session.tf.frames() == ("base_link", "laser")

        objects.publish(f'{{"targets": [{{"id": "a", "position": [{huge}, 0, 0]}}]}}')
        objects.publish(f'{{"targets": {deep}}}')
        objects.publish(" " * 300_001)
        objects.publish('{"targets": [{"id": {"x": 1}, "position": [1, 2, 3]}]}')
        _write_bytes(raw["objects"][1], String, _cdr_string(b'{"targets": "\xff\xfe [bold]"}'))
        request.publish('{"window": ' + deep[:30_000] + "}")
        request.publish(f'{{"window": {huge}}}')
        request.publish("x" * 70_000)
        _write_bytes(raw["request"][1], String, _cdr_string(b"\xc3\x28"))
        answer.publish('{"target": ' + deep[:30_000] + "}")
        answer.publish("a")  # no question is waiting
        answer.publish('{"target": true}')
        _write_bytes(raw["answer"][1], String, _cdr_string(b"\xed\xa0\x80"))  # an encoded surrogate
        for field, value in (
            ("translation.x", math.nan),
            ("rotation.w", math.inf),
            ("rotation.w", 0.0),
            ("translation.z", 1e300),
        ):
            (msg,) = pub.messages(early.time, early.people, "world")
            tf = msg.transforms[0]
            part, axis = field.split(".")
            setattr(getattr(tf.transform, part), axis, value)
            raw_tf.write(TFMessage(transforms=[tf]))
        # A child frame that is not UTF-8. (Cyclone's C layer itself refuses CDR that is truncated or
        # inconsistent, on writing and on receiving; what it passes on is well-formed but for the text.)
        whole = pub.messages(early.time, early.people, "world")[0].serialize()
        assert whole.count(b"head_1") == 1
        _write_bytes(raw_tf, TFMessage, whole.replace(b"head_1", b"\xffead_1"))
        until(lambda: node.stats["bad_messages"] == 19)
        assert node.frame is None  # no valid skeleton transform yet

        published = [p for _, ps in _play(node, pub, stream) for p in ps]
    assert [(p["person"], p["arm"], p["decision"], p["target"]) for p in published] == [
        ("1", "right", "unique", "a")
    ]
    assert "request" not in published[0]
    assert node.candidates is CANDS and node.frame == "world"
    assert node.rejected == {
        "objects": {"bad JSON": 2, "too large": 1, "invalid": 1, "undecodable": 1},
        "request": {"bad JSON": 2, "too large": 1, "undecodable": 1},
        "answer": {"bad JSON": 1, "no question": 1, "invalid": 1, "undecodable": 1},
        "tf": {"non-finite": 3, "bad rotation": 1, "out of range": 1, "undecodable": 1},
    }
    assert node.stats["bad_messages"] == 19
    # One warning per topic and reason (rate-limited), each one short line.
    assert len(warnings) == sum(len(reasons) for reasons in node.rejected.values()) == 15
    assert all(len(w) <= 400 and "\n" not in w for w in warnings)


def _still(n_frames: int) -> SkeletonStream:
    """Someone standing still for ``n_frames`` frames at 30 Hz, stamped from now."""
    stream, _ = scripted_stream([Segment("rest", (n_frames - 0.5) / 30.0)], rate=30, start=time.time())
    return stream


def test_a_burst_beyond_the_dds_history_is_processed_whole(domain: int) -> None:
    # The node is slow (10 ms a TF message) and 400 messages come at once, four times what its DDS reader
    # keeps: it takes them into its backlog between two messages, so none is overwritten.
    stream = _still(400)
    assert len(stream) == 400
    with _node(domain) as node, TFPublisher(domain, names="deixis") as pub:
        _connect(pub)
        handle = node.session.handle

        def slow(event: Any) -> Any:
            time.sleep(0.01)
            return handle(event)

        node.session.handle = slow  # type: ignore[method-assign]

        def burst() -> None:
            for frame in stream.frames():
                pub.publish(frame.time, frame.people, stream.frame)

        thread = threading.Thread(target=burst)
        thread.start()
        deadline = time.monotonic() + 60.0
        while node.stats["tf_messages"] < 400 and time.monotonic() < deadline:
            node.spin_once(0.1)
        thread.join()
    assert node.stats["tf_messages"] == 400 and node.stats["frames"] == 400
    assert node.stats["overload_dropped"] == 0
    assert node.backlog_peak > 100  # more waited at once than DDS would have kept


def test_a_full_backlog_drops_the_oldest_and_says_so(domain: int) -> None:
    stream = _still(60)
    warnings: list[str] = []

    def on_publish(role: str, payload: Any) -> None:
        if role == "error":
            warnings.append(str(payload))

    config = NodeConfig(domain=domain, tracker="deixis", max_backlog_bytes=5000)
    with (
        PointingNode(MODEL, CANDS, config=config, on_publish=on_publish) as node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        _connect(pub)
        for frame in stream.frames():
            pub.publish(frame.time, frame.people, stream.frame)
        deadline = time.monotonic() + 30.0
        while (
            len(node._tf_reader.read(N=100)) < 60 and time.monotonic() < deadline
        ):  # all arrived, none taken
            time.sleep(0.05)
        node.spin_once(0.0)
    dropped = node.stats["overload_dropped"]
    assert node.stats["tf_messages"] + dropped == 60
    assert dropped >= 55  # 5000 bytes hold two or three frames of one person
    assert node.rejected["tf"]["overload"] == dropped and node.stats["bad_messages"] == 0
    (warning,) = warnings
    assert f"{dropped} message(s) dropped unread" in warning


def test_max_backlog_bytes_is_checked() -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="max_backlog_bytes"):
            NodeConfig(max_backlog_bytes=bad)  # type: ignore[arg-type]
