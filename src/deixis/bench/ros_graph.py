"""The node proven across processes: a TF player, the node and a subscriber as separate OS processes.

:func:`run_graph` starts, each as its own ``python -m deixis`` process on one random DDS domain of
the loopback: ``deixis ros record`` (the node's outputs into a rosbag2 MCAP bag), ``deixis ros
run`` (the node, ``--stats`` to a file), and ``deixis ros play --json`` (a recording as live TF,
one ``TFMessage`` per frame, restamped to now, logging when each frame went out). The calling
process is the checking subscriber (:class:`~deixis.ros.bag.RawListener` on the node's outputs):

- every result must be one that ``deixis resolve --skeleton REC --fired --json`` prints for the
  frames that were played (run as a process too), with the same person, arm, onset, decision,
  target and ``final`` flag (``--trigger fired``: the at-fire rows, ``final`` false; ``final``:
  the others). Results are matched by the frame their stamp says they fired at;
- every message's bytes must be the CDR ``rosbags`` writes for it (deserialised and serialised
  again), up to the zero padding to a multiple of 4 bytes Cyclone DDS adds;
- the bag must hold what the subscriber received, byte for byte, and ``rosbags`` must read it
  with the message definitions in the file alone;
- latency: from the moment the player had written the frame a gesture fired at (its log) to the
  moment the subscriber took the ``PointingResult`` (both on this host's wall clock);
- results lost: expected ones that never came. The node's own accounting says why (TF it dropped
  from a full backlog, frames without a transform); TF lost between the processes is what the
  player sent minus what the node took.

The camera path (:func:`run_camera_graph`): ``deixis ros play-rgbd FOLDER --json`` replays real RGB-D
frames as ``sensor_msgs`` Image, aligned depth and CameraInfo at their rate, ``deixis ros run
--camera`` finds the person and the objects on them with ``deixis run``'s pipeline, and every
result must be what ``deixis run FOLDER --json`` (a process too) says at the same frame: person,
arm, onset, frames, decision, target, ``final`` and the candidates' ids; the latency is from the
moment the player had written the colour image of the frame a gesture fired at to the moment the
subscriber took the ``PointingResult``; the node counts the frames it dropped because its
pipeline was busy.

Scenarios (:func:`scenarios`): 1, 4 and 16 simulated people (:func:`people_recording`, deterministic)
at 30 Hz; a player killed with SIGKILL mid-recording and restarted from the next frame
(``--start-offset``); the recording replayed at 10x. ``python -m deixis.bench.ros_graph`` runs them
and prints one table row each (``--quick``: shorter recordings, fewer scenarios; ``--json FILE``
writes every number).
"""

from __future__ import annotations

import json
import os
import random
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

__all__ = [
    "TARGETS",
    "CameraRun",
    "GraphRun",
    "Scenario",
    "frame_cost",
    "people_recording",
    "run_camera_graph",
    "run_graph",
    "scenarios",
]

#: Four point targets on a table 2 m in front of the people (x forward, y left, z up; metres).
TARGETS = np.array([(2.0, y, 0.8) for y in (-1.2, -0.4, 0.4, 1.2)])
_TARGET_IDS = ("t1", "t2", "t3", "t4")
_RATE = 30.0


def people_recording(n_people: int, duration: float = 60.0, *, seed: int = 0) -> Any:
    """A deterministic recording of ``n_people`` simulated people pointing at :data:`TARGETS`.

    They stand on a grid (rows 0.9 m apart, four to a row, 1.2 m apart), facing the targets, and
    each points again and again (raise, hold 1 s, lower, rest), at the targets in turn, with the
    arm on the target's side, starting at staggered times. One 30 Hz clock for everyone (with a
    little timing jitter), joints with 2 mm noise, openni_tracker's joints only (what ``deixis ros
    play`` publishes by default), in the frame ``openni_depth_frame``. Returns the
    :class:`~deixis.skeleton.stream.SkeletonStream`.
    """
    from deixis.errors import InputError
    from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
    from deixis.sim.people import SyntheticPerson
    from deixis.skeleton.readers.rosbag import tf_joint_name
    from deixis.skeleton.stream import SkeletonStream, Track

    if not 1 <= n_people <= 64:
        raise InputError(f"n_people must be between 1 and 64, got {n_people}")
    if not duration >= 5.0:
        raise InputError(f"duration must be at least 5 s, got {duration}")
    rng = np.random.default_rng(seed)
    n_frames = int(duration * _RATE)
    jitter = np.clip(rng.normal(0.0, 0.002, n_frames), -0.005, 0.005)
    times = np.arange(n_frames) / _RATE + jitter
    tracks = []
    for k in range(n_people):
        row, col = divmod(k, 4)
        position = (-0.9 * row, -1.8 + 1.2 * col, 0.0)
        person = SyntheticPerson(position=position, height=1.6 + 0.05 * (k % 5))
        script = [Segment("rest", 0.3 + (0.37 * k) % 2.0)]
        used = script[0].duration
        g = 0
        while True:
            target = TARGETS[(k + g) % len(TARGETS)]
            arm = "right" if target[1] < position[1] else "left"
            part = pointing_script(target, arm=arm, before=0.6, move=0.5, hold=1.0, after=0.4)
            length = sum(s.duration for s in part)
            if used + length > duration - 0.5:
                break
            script += part
            used += length
            g += 1
        script.append(Segment("rest", duration - used + 1.0))
        stream, _ = scripted_stream(
            script, person=person, person_id=str(k + 1), rate=_RATE, noise=0.002, rng=int(rng.integers(2**31))
        )
        track = stream.tracks[0]
        keep = [i for i, j in enumerate(track.joints) if tf_joint_name(j, "openni") is not None]
        tracks.append(
            Track(
                track.person,
                times,
                tuple(track.joints[i] for i in keep),
                track.positions[:n_frames, keep],
            )
        )
    return SkeletonStream(tuple(tracks), frame="openni_depth_frame", source=f"{n_people} simulated people")


@dataclass(frozen=True)
class Scenario:
    """One cross-process run: how many people, how fast, whether the player dies mid-way."""

    name: str
    people: int
    speed: float = 1.0
    trigger: Literal["fired", "final"] = "fired"
    restart_after: float | None = None  # s of the recording: SIGKILL the player there, start another
    duration: float = 60.0


class _Latencies:
    """The latency percentiles of a run's ``latencies_ms``."""

    latencies_ms: list[float]

    @property
    def p50_ms(self) -> float:
        """Median latency (ms), NaN without results."""
        return float(np.median(self.latencies_ms)) if self.latencies_ms else float("nan")

    @property
    def p99_ms(self) -> float:
        """99th percentile of the latency (ms, linear interpolation), NaN without results."""
        return float(np.percentile(self.latencies_ms, 99)) if self.latencies_ms else float("nan")


@dataclass
class GraphRun(_Latencies):
    """What :func:`run_graph` measured (the module docstring defines each number)."""

    scenario: Scenario
    expected: int = 0
    delivered: int = 0
    lost: int = 0
    different: list[str] = field(default_factory=list)
    extra: list[str] = field(default_factory=list)
    latencies_ms: list[float] = field(default_factory=list)
    tf_sent: int = 0
    tf_taken: int = 0
    frames_played: int = 0
    play_seconds: float = 0.0
    node_stats: dict[str, Any] = field(default_factory=dict)
    messages_checked: int = 0
    cdr_mismatches: list[str] = field(default_factory=list)
    bag_counts: dict[str, int] = field(default_factory=dict)
    bag_matches: bool = False
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    wall_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON-able), the percentiles included."""
        out = asdict(self)
        out["p50_ms"], out["p99_ms"] = self.p50_ms, self.p99_ms
        return out


def scenarios(*, quick: bool = False) -> list[Scenario]:
    """The runs of the report: 1, 4, 16 people at 30 Hz; a player restart; 10x bursts."""
    if quick:
        return [
            Scenario("1 person, 30 Hz", 1, duration=15.0),
            Scenario("4 people, player killed and restarted", 4, restart_after=7.0, duration=15.0),
            Scenario("4 people, 10x", 4, speed=10.0, duration=15.0),
        ]
    return [
        Scenario("1 person, 30 Hz", 1),
        Scenario("4 people, 30 Hz", 4),
        Scenario("16 people, 30 Hz", 16),
        Scenario("4 people, player killed and restarted", 4, restart_after=29.0),
        Scenario("1 person, 10x", 1, speed=10.0),
        Scenario("16 people, 10x", 16, speed=10.0),
    ]


# -- processes -----------------------------------------------------------------------------------------


def _deixis(args: Sequence[str], work: Path, name: str) -> subprocess.Popen[bytes]:
    """Start ``python -m deixis ARGS`` with stdout and stderr into ``work/NAME.out`` and ``.err``."""
    out = (work / f"{name}.out").open("wb")
    err = (work / f"{name}.err").open("wb")
    env = dict(os.environ)
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "deixis", *args],
            cwd=work,
            stdout=out,
            stderr=err,
            env=env,
            preexec_fn=_default_sigint,
        )
    finally:
        out.close()
        err.close()


def _default_sigint() -> None:
    # A child of a non-interactive shell's background job inherits SIGINT ignored; give it back.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for(predicate: Any, limit: float, what: str, procs: Sequence[subprocess.Popen[bytes]] = ()) -> None:
    deadline = time.monotonic() + limit
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"{what}: not within {limit:g} s")
        for p in procs:
            if p.poll() is not None:
                raise RuntimeError(f"{what}: {p.args!r} exited with {p.returncode}")
        time.sleep(0.05)


def _stop(proc: subprocess.Popen[bytes], sig: int = signal.SIGINT, grace: float = 30.0) -> int | None:
    """Send ``sig`` to a process this module started and wait for it; kill it after ``grace`` s."""
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10.0)
    return proc.returncode


def _log(path: Path) -> list[dict[str, Any]]:
    """The JSON lines ``deixis ros play --json`` wrote (a line cut by SIGKILL is left out)."""
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def _expected(recording: Path, targets: Path, work: Path, name: str) -> list[dict[str, Any]]:
    """What ``deixis resolve --skeleton REC --fired --json`` prints (the reference)."""
    args = ["resolve", "--skeleton", str(recording), "--targets", str(targets)]
    args += ["--ray", "head-hand", "--no-correction", "--fired", "--json"]
    proc = _deixis(args, work, name)
    if proc.wait(300) != 0:
        raise RuntimeError(f"deixis resolve failed: {(work / f'{name}.err').read_text()}")
    return [json.loads(line) for line in (work / f"{name}.out").read_text().splitlines() if line.strip()]


# -- checks --------------------------------------------------------------------------------------------


def _padded_equal(raw: bytes, ref: bytes) -> bool:
    """``raw`` is ``ref`` followed by fewer than 4 zero bytes, to a multiple of 4 (Cyclone's padding)."""
    tail = raw[len(ref) :]
    return raw[: len(ref)] == ref and len(tail) < 4 and not tail.strip(b"\x00") and len(raw) % 4 == 0


def _check_cdr(received: list[tuple[str, int, bytes]], run: GraphRun) -> None:
    from rosbags.serde import SerdeError

    from deixis.ros.bag import TOPICS, typestore

    store = typestore()
    for topic, _, raw in received:
        type_name = TOPICS[topic].type_name
        try:
            msg = store.deserialize_cdr(raw, type_name)
            ref = bytes(store.serialize_cdr(msg, type_name))
        except (SerdeError, ValueError, IndexError, struct.error) as err:
            run.cdr_mismatches.append(f"{topic}: rosbags cannot read it: {err!r}")
            continue
        run.messages_checked += 1
        if not _padded_equal(raw, ref):
            run.cdr_mismatches.append(f"{topic}: {len(raw)} bytes, rosbags writes {len(ref)} different ones")


def _check_bag(bag: Path, received: list[tuple[str, int, bytes]], run: GraphRun) -> None:
    from rosbags.highlevel import AnyReader

    got: list[tuple[str, bytes]] = []
    with AnyReader([bag]) as reader:
        run.bag_counts = {c.topic: c.msgcount for c in reader.connections}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # with the definitions the bag itself holds
            got.append((conn.topic, bytes(raw)))
    run.bag_matches = sorted(got) == sorted((t, raw) for t, _, raw in received)


def _match(
    results: list[tuple[int, Any]],
    payloads: list[dict[str, Any]],
    logs: list[list[dict[str, Any]]],
    expected: list[list[dict[str, Any]]],
    trigger: str,
    run: GraphRun,
) -> None:
    """Match each result to the reference by the frame it fired at; fill delivered, lost, latency."""
    frames = [(part, row) for part, rows in enumerate(logs) for row in rows]
    stamps = np.array([row["stamp"] for _, row in frames])

    def frame_of(stamp: float) -> tuple[int, dict[str, Any]] | None:
        if not len(stamps):
            return None
        i = int(np.argmin(np.abs(stamps - stamp)))
        return frames[i] if abs(stamps[i] - stamp) < 1e-4 else None

    want: dict[tuple[int, str, str, float], dict[str, Any]] = {}
    for part, rows in enumerate(expected):
        for row in rows:
            if bool(row["final"]) == (trigger == "final"):
                want[(part, str(row["person"]), str(row["arm"]), round(float(row["fired"]), 3))] = row
    run.expected = len(want)
    seen: set[tuple[int, str, str, float]] = set()
    for payload in payloads:
        hit = frame_of(float(payload["fired"]))
        if hit is None:
            run.extra.append(
                f"{payload['person']} {payload['arm']} at {payload['fired']}: no frame sent then"
            )
            continue
        part, row = hit
        offset = float(row["stamp"]) - float(row["time"])
        key = (part, str(payload["person"]), str(payload["arm"]), round(float(row["time"]), 3))
        ref = want.get(key)
        if ref is None or key in seen:
            run.extra.append(f"{key}: {payload['decision']} {payload['target']} (not in the reference)")
            continue
        seen.add(key)
        mine = (payload["decision"], payload["target"], bool(payload["final"]), int(payload["frames"]))
        theirs = (ref["decision"], ref["target"], bool(ref["final"]), int(ref["frames"]))
        onset_ok = abs(float(payload["onset"]) - offset - float(ref["onset"])) < 1e-4
        if mine != theirs or not onset_ok:
            run.different.append(f"{key}: node {mine}, resolve {theirs}")
    run.delivered = len(seen)
    run.lost = len(want) - len(seen)
    for recv_ns, stamp in results:
        hit = frame_of(stamp)
        if hit is not None:
            run.latencies_ms.append((recv_ns * 1e-9 - float(hit[1]["sent"])) * 1e3)


# -- the run -------------------------------------------------------------------------------------------


class _Receiver(threading.Thread):
    """Takes what the listener receives, as it arrives, in a thread of its own (receive times)."""

    def __init__(self, listener: Any) -> None:
        super().__init__(daemon=True)
        self._listener = listener
        self._done = threading.Event()
        self._lock = threading.Lock()
        self.got: list[tuple[str, int, bytes]] = []
        self.last = time.monotonic()

    def run(self) -> None:
        while not self._done.is_set():
            got = self._listener.receive(0.05)
            if got:
                with self._lock:
                    self.got += got
                self.last = time.monotonic()

    def count(self, topic: str) -> int:
        with self._lock:
            return sum(t == topic for t, _, _ in self.got)

    def stop(self) -> None:
        self._done.set()
        self.join(10.0)


def run_graph(
    scenario: Scenario,
    work: Path | None = None,
    *,
    seed: int = 0,
    limit: float = 120.0,
    domain: int | None = None,
) -> GraphRun:
    """Run one scenario across processes (module docstring); returns what was measured.

    ``work`` holds the recording, the logs and the bag (a temporary folder by default, removed
    after). ``limit`` (s) bounds each wait (for the processes to start, for results to come).
    ``domain``: the DDS domain (default: a random one in 201-232, apart from the tests' 100-200, so
    that a test run elsewhere on the machine does not share it).
    """
    from deixis.outputs import write_text
    from deixis.ros.bag import OUTPUT_TOPICS, RawListener
    from deixis.ros.messages import PointingResult, String, ns_from_time
    from deixis.skeleton.readers import read_skeleton, write_skeleton

    if work is None:
        with tempfile.TemporaryDirectory(prefix="deixis-ros-graph-") as tmp:
            return run_graph(scenario, Path(tmp), seed=seed, limit=limit, domain=domain)
    t_start = time.monotonic()
    run = GraphRun(scenario)
    recording, targets = work / "recording.csv", work / "targets.csv"
    write_skeleton(people_recording(scenario.people, scenario.duration, seed=seed), recording)
    stream = read_skeleton(recording)  # what the player and deixis resolve read
    lines = [f"{i},{x!r},{y!r},{z!r}" for i, (x, y, z) in zip(_TARGET_IDS, TARGETS.tolist(), strict=True)]
    write_text(targets, "id,x,y,z\n" + "\n".join(lines) + "\n")
    if domain is None:
        domain = random.SystemRandom().randint(201, 232)
    d = ["--domain", str(domain)]
    procs: dict[str, subprocess.Popen[bytes]] = {}
    receiver: _Receiver | None = None
    listener: RawListener | None = None
    try:
        listener = RawListener(domain, OUTPUT_TOPICS)
        procs["record"] = _deixis(["ros", "record", "bag", *d], work, "record")
        _wait_for(
            lambda: b"recording" in (work / "record.err").read_bytes(),
            limit,
            "recorder",
            [procs["record"]],
        )
        node = ["ros", "run", "--targets", "targets.csv", "--ray", "head-hand", "--no-correction", *d]
        node += ["--trigger", scenario.trigger, "--json", "--stats", "stats.json"]
        procs["node"] = _deixis(node, work, "node")
        _wait_for(lambda: listener.wait_for_publishers("/deixis/result", 0.1), limit, "node", [procs["node"]])
        receiver = _Receiver(listener)
        receiver.start()
        play = [
            "ros",
            "play",
            "recording.csv",
            *d,
            "--speed",
            str(scenario.speed),
            "--json",
            "--wait",
            "30",
        ]
        procs["play"] = _deixis(play, work, "play")
        logs = [work / "play.out"]
        if scenario.restart_after is not None:
            cut = scenario.restart_after
            _wait_for(
                lambda: any(r["time"] >= cut for r in _log(logs[0])[-2:]),
                limit,
                "player",
                [procs["play"]],
            )
            procs["play"].kill()  # SIGKILL: no goodbye on DDS, no flush
            procs["play"].wait(30)
            last = _log(logs[0])[-1]["time"]
            times = [float(t) for t in stream.tracks[0].time]
            nxt = next(t for t in times if t > last + 1e-9)
            offset = 0.5 * (last + nxt) - stream.start
            procs["play2"] = _deixis([*play, "--start-offset", f"{offset:.6f}"], work, "play2")
            logs.append(work / "play2.out")
            procs["play2"].wait(limit + scenario.duration / scenario.speed)
        else:
            procs["play"].wait(limit + scenario.duration / scenario.speed)

        # The reference for the frames that went out, part by part.
        parts = [_log(p) for p in logs]
        expected: list[list[dict[str, Any]]] = []
        for k, rows in enumerate(parts):
            if not rows:
                expected.append([])
                continue
            part = stream.between(rows[0]["time"] - 1e-6, rows[-1]["time"] + 1e-6)
            path = work / f"part{k}.csv"
            write_skeleton(part, path)
            expected.append(_expected(path, targets, work, f"resolve{k}"))
        n_expected = sum(bool(r["final"]) == (scenario.trigger == "final") for rows in expected for r in rows)

        # Until every expected result came, or nothing came for a while after the node caught up.
        while time.monotonic() - receiver.last < 10.0 and time.monotonic() - t_start < limit * 4:
            if n_expected and receiver.count("/deixis/result") >= n_expected:
                time.sleep(1.0)  # the markers go out last
                break
            time.sleep(0.1)
        run.exit_codes["node"] = _stop(procs["node"])
        time.sleep(0.5)
        run.exit_codes["record"] = _stop(procs["record"])
        receiver.stop()
        received = receiver.got
        for name in ("play", "play2"):
            if name in procs:
                run.exit_codes[name] = procs[name].returncode
    finally:
        if receiver is not None:
            receiver.stop()
        if listener is not None:
            listener.close()
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)

    stats_path = work / "stats.json"
    run.node_stats = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    run.frames_played = sum(len(rows) for rows in parts)
    run.tf_sent = sum(int(r["messages"]) for rows in parts for r in rows)
    s = run.node_stats.get("stats", {})
    run.tf_taken = int(s.get("tf_messages", 0)) + int(s.get("overload_dropped", 0))
    run.play_seconds = sum(rows[-1]["sent"] - rows[0]["sent"] for rows in parts if rows)
    results: list[tuple[int, float]] = []
    payloads: list[dict[str, Any]] = []
    for topic, recv_ns, raw in received:
        if topic == "/deixis/result":
            msg = PointingResult.deserialize(raw)
            results.append((recv_ns, ns_from_time(msg.header.stamp) * 1e-9))
        elif topic == "/deixis/resolution":
            payloads.append(json.loads(String.deserialize(raw).data))
    _match(results, payloads, parts, expected, scenario.trigger, run)
    _check_cdr(received, run)
    if (work / "bag").is_dir():
        _check_bag(work / "bag", received, run)
    run.wall_seconds = time.monotonic() - t_start
    return run


@dataclass
class CameraRun(_Latencies):
    """What :func:`run_camera_graph` measured (the module docstring defines each number)."""

    frames: int = 0
    fps: float = 0.0
    expected: int = 0
    delivered: int = 0
    lost: int = 0
    different: list[str] = field(default_factory=list)
    extra: list[str] = field(default_factory=list)
    latencies_ms: list[float] = field(default_factory=list)
    max_distance_difference: float = 0.0
    frames_played: int = 0
    node_stats: dict[str, Any] = field(default_factory=dict)
    messages_checked: int = 0
    cdr_mismatches: list[str] = field(default_factory=list)
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    warmup: str = ""
    wall_seconds: float = 0.0

    @property
    def dropped(self) -> int:
        """Frames the node dropped because its pipeline was busy."""
        return int(self.node_stats.get("stats", {}).get("camera_dropped", 0))

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON-able), the percentiles and the drops included."""
        out = asdict(self)
        p50, p99 = self.p50_ms, self.p99_ms
        out["p50_ms"] = None if np.isnan(p50) else p50
        out["p99_ms"] = None if np.isnan(p99) else p99
        out["dropped"] = self.dropped
        return out


def run_camera_graph(
    folder: Path,
    pose_model: Path,
    work: Path | None = None,
    *,
    fps: float = 5.0,
    hold_time: float = 0.3,
    max_frames: int | None = None,
    trigger: Literal["fired", "final"] = "fired",
    limit: float = 120.0,
    domain: int | None = None,
    cloud: bool = False,
    queue: int = 1,
    reliable: bool | None = None,
) -> CameraRun:
    """The camera path across processes (module docstring) on the RGB-D frames of ``folder``.

    ``fps`` and ``hold_time`` are ``deixis run``'s options (the real sequence has no timestamps: its
    page assumes 5 frames a second and a 0.3 s hold); ``max_frames`` plays only the first frames.
    ``domain`` as for :func:`run_graph`. ``cloud``: the player publishes each frame as one organised
    ``PointCloud2`` and the node reads that (``--cloud-topic``) instead of the images. ``queue``: the
    node's ``--camera-queue`` (1: the latest frame only, as live). ``reliable``: the node reads the
    camera reliably (``--camera-reliable``; the player writes reliably either way); default: for clouds
    only, images best effort as from a live driver (which may then lose a sample on a loaded machine).
    """
    from deixis.ros.bag import OUTPUT_TOPICS, RawListener
    from deixis.ros.messages import PointingResult, String, ns_from_time

    if work is None:
        with tempfile.TemporaryDirectory(prefix="deixis-ros-camera-") as tmp:
            return run_camera_graph(
                folder, pose_model, Path(tmp), fps=fps, hold_time=hold_time, max_frames=max_frames,
                trigger=trigger, limit=limit, domain=domain, cloud=cloud, queue=queue,
                reliable=reliable,
            )  # fmt: skip
    t_start = time.monotonic()
    run = CameraRun(fps=fps)
    folder, pose_model = Path(folder).resolve(), Path(pose_model).resolve()
    common = ["--fps", str(fps)] + ([] if max_frames is None else ["--max-frames", str(max_frames)])
    clouds = ["--cloud-topic", "/camera/depth/color/points"] if cloud else []
    reliable_args = ["--camera-reliable"] if (cloud if reliable is None else reliable) else []
    ref = ["run", str(folder), "--pose-model", str(pose_model), "--hold-time", str(hold_time), "--json"]
    if _deixis([*ref, *common], work, "reference").wait(limit * 4) != 0:
        raise RuntimeError(f"deixis run failed: {(work / 'reference.err').read_text()}")
    expected = [
        json.loads(line) for line in (work / "reference.out").read_text().splitlines() if line.strip()
    ]
    if domain is None:
        domain = random.SystemRandom().randint(201, 232)
    d = ["--domain", str(domain)]
    procs: dict[str, subprocess.Popen[bytes]] = {}
    receiver: _Receiver | None = None
    listener: RawListener | None = None
    try:
        listener = RawListener(domain, OUTPUT_TOPICS)
        node = ["ros", "run", "--camera", "--pose-model", str(pose_model), "--hold-time", str(hold_time), *d]
        node += ["--trigger", trigger, "--json", "--stats", "stats.json", *clouds, *reliable_args]
        node += ["--camera-queue", str(queue)]
        procs["node"] = _deixis(node, work, "node")
        _wait_for(
            lambda: b"camera ready" in (work / "node.err").read_bytes(), limit * 2, "node", [procs["node"]]
        )
        run.warmup = (work / "node.err").read_text().strip().splitlines()[-1]
        receiver = _Receiver(listener)
        receiver.start()
        play = ["ros", "play-rgbd", str(folder), *d, *common, "--json", "--wait", "30", *clouds]
        procs["play"] = _deixis(play, work, "play")
        n_frames = max_frames if max_frames is not None else len(list((folder / "color").glob("*.png")))
        procs["play"].wait(limit + n_frames / fps)
        n_expected = sum(bool(r["final"]) == (trigger == "final") for r in expected)
        while time.monotonic() - receiver.last < 10.0 and time.monotonic() - t_start < limit * 4:
            if n_expected and receiver.count("/deixis/result") >= n_expected:
                time.sleep(1.0)  # the markers go out last
                break
            time.sleep(0.1)
        run.exit_codes["node"] = _stop(procs["node"])
        receiver.stop()
        received = receiver.got
        run.exit_codes["play"] = procs["play"].returncode
    finally:
        if receiver is not None:
            receiver.stop()
        if listener is not None:
            listener.close()
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    stats_path = work / "stats.json"
    run.node_stats = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    log = _log(work / "play.out")
    run.frames_played = run.frames = len(log)
    stamps = np.array([int(r["stamp"]) for r in log], dtype=np.int64)
    t0 = int(stamps[0]) if len(stamps) else 0

    def row_of(stamp_s: float) -> dict[str, Any] | None:
        if not len(stamps):
            return None
        i = int(np.argmin(np.abs((stamps - t0) * 1e-9 - (stamp_s - t0 * 1e-9))))
        return log[i] if abs((int(stamps[i]) - t0) * 1e-9 - (stamp_s - t0 * 1e-9)) < 1e-4 else None

    want = {(r["frame"], r["arm"]): r for r in expected if bool(r["final"]) == (trigger == "final")}
    run.expected = len(want)
    seen: set[tuple[str, str]] = set()
    for topic, recv_ns, raw in received:
        if topic == "/deixis/result":
            stamp = ns_from_time(PointingResult.deserialize(raw).header.stamp) * 1e-9
            hit = row_of(stamp)
            if hit is not None:
                run.latencies_ms.append((recv_ns * 1e-9 - float(hit["sent"])) * 1e3)
        if topic != "/deixis/resolution":
            continue
        payload = json.loads(String.deserialize(raw).data)
        hit = row_of(float(payload["fired"]))
        # deixis run names a gesture by the frame it is reported at: the fired frame, or (final) later.
        key = (hit["frame"] if hit is not None else "?", str(payload["arm"]))
        if trigger == "final":
            key = next((k for k, r in want.items() if _same_hold(r, payload, log, t0)), key)
        reference = want.get(key)
        if reference is None or key in seen:
            run.extra.append(f"{key}: {payload['decision']} {payload['target']} (not in deixis run's output)")
            continue
        seen.add(key)
        mine = _camera_summary(payload, t0)
        theirs = _camera_summary(reference, 0)
        if mine != theirs:
            run.different.append(f"{key}: node {mine}, deixis run {theirs}")
        dist = [
            abs(float(a["distance"]) - float(b["distance"]))
            for a, b in zip(payload["candidates"], reference["candidates"], strict=False)
            if a["distance"] is not None and b["distance"] is not None
        ]
        run.max_distance_difference = max([run.max_distance_difference, *dist])
    run.delivered = len(seen)
    run.lost = len(want) - len(seen)
    _check_cdr(received, run)  # type: ignore[arg-type]
    run.wall_seconds = time.monotonic() - t_start
    return run


def _camera_summary(row: dict[str, Any], t0_ns: int) -> tuple[Any, ...]:
    """What must agree between the node and ``deixis run``: who, which arm, when, what was decided."""
    onset = round(float(row["onset"]) - t0_ns * 1e-9, 3)
    ids = tuple(str(c["id"]) for c in row["candidates"])
    return (str(row["person"]), row["arm"], onset, int(row["frames"]), bool(row["final"]),
            row["decision"], row["target"], ids)  # fmt: skip


def _same_hold(
    reference: dict[str, Any], payload: dict[str, Any], log: list[dict[str, Any]], t0: int
) -> bool:
    onset = float(payload["onset"]) - t0 * 1e-9
    return reference["arm"] == payload["arm"] and abs(float(reference["onset"]) - onset) < 1e-3


def frame_cost(n_people: int, duration: float = 20.0, *, seed: int = 0) -> dict[str, float]:
    """The node's own work per frame of :func:`people_recording` (ms), in one thread, without DDS.

    Each frame is encoded as the player sends it, then decoded and handed to a
    :class:`~deixis.ros.session.PointingSession` as the node does. Keys: ``median_ms`` over frames
    where nothing fired, ``firing_median_ms`` over frames that published, ``frames``.
    """
    from deixis.model import load_model
    from deixis.resolve.candidates import Candidates
    from deixis.resolve.decide import ResolverConfig
    from deixis.ros.cdr import decode_tf_message, encode_tf_message
    from deixis.ros.session import PointingSession, TFReceived, TFSample
    from deixis.skeleton.readers.rosbag import tf_joint_name

    stream = people_recording(n_people, duration, seed=seed)
    clock = [0.0]
    session = PointingSession(
        load_model("NI-Head-Hand"),
        Candidates.from_points(list(_TARGET_IDS), TARGETS),
        clock=lambda: clock[0],
        resolver=ResolverConfig(correction=False),
    )
    start = 1_700_000_000
    quiet: list[float] = []
    firing: list[float] = []
    for frame in stream.frames():
        ns = start * 1_000_000_000 + round(frame.time * 1e9)
        sec, nanosec = divmod(ns, 1_000_000_000)
        cdr = encode_tf_message(
            TFSample(
                stream.frame,
                f"{tf_joint_name(j, 'openni')}_{person}",
                sec,
                nanosec,
                (float(xyz[0]), float(xyz[1]), float(xyz[2])),
            )
            for person, pose in frame.people.items()
            for j, xyz in pose.joints.items()
        )
        clock[0] = start + frame.time
        t0 = time.perf_counter()
        out = session.handle(TFReceived(decode_tf_message(cdr)))
        out += session.tick()
        (firing if out else quiet).append(time.perf_counter() - t0)
    return {
        "median_ms": float(np.median(quiet)) * 1e3,
        "firing_median_ms": float(np.median(firing)) * 1e3 if firing else float("nan"),
        "frames": float(len(quiet) + len(firing)),
    }


def _row(r: GraphRun) -> str:
    s = r.node_stats.get("stats", {})
    rate = r.frames_played / r.play_seconds if r.play_seconds > 0 else float("nan")
    return (
        f"| {r.scenario.name} | {r.expected} | {r.delivered} | {r.lost} | {len(r.different)} | "
        f"{r.p50_ms:.1f} | {r.p99_ms:.1f} | {rate:.0f} | {r.tf_sent - r.tf_taken} | "
        f"{s.get('overload_dropped', 0)} | {r.node_stats.get('backlog_peak', 0)} | "
        f"{r.messages_checked - len(r.cdr_mismatches)}/{r.messages_checked} | "
        f"{'yes' if r.bag_matches else 'no'} |"
    )


HEADER = (
    "| scenario | expected | delivered | lost | different | p50 ms | p99 ms | frames/s played | "
    "TF lost between processes | TF dropped by the node | backlog peak | CDR as rosbags | bag = received |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


CAMERA_HEADER = (
    "| frames | expected | delivered | lost | different | p50 ms | p99 ms | dropped (busy) | processed | "
    "max |D node - D run| | CDR as rosbags |\n|---|---|---|---|---|---|---|---|---|---|---|"
)


def _main(argv: list[str] | None = None) -> None:  # pragma: no cover - a command-line entry
    """``python -m deixis.bench.ros_graph [--quick] [--json FILE] [--frame-costs]``: run, print the table.

    ``--frame-costs`` prints :func:`frame_cost` for 1, 4 and 16 people instead; ``--camera FOLDER MODEL``
    runs :func:`run_camera_graph` on a folder of RGB-D frames with a pose model, ``--repeat N`` times,
    at ``--fps F`` (default 5), as organised point clouds with ``--cloud``.
    """
    args = sys.argv[1:] if argv is None else argv
    if "--camera" in args:
        i = args.index("--camera")
        folder, model = Path(args[i + 1]), Path(args[i + 2])
        repeat = int(args[args.index("--repeat") + 1]) if "--repeat" in args else 1
        fps = float(args[args.index("--fps") + 1]) if "--fps" in args else 5.0
        cloud = "--cloud" in args
        camera_runs = []
        sys.stdout.write(CAMERA_HEADER + "\n")
        for _ in range(repeat):
            cr = run_camera_graph(folder, model, fps=fps, cloud=cloud)
            camera_runs.append(cr)
            st = cr.node_stats.get("stats", {})
            sys.stdout.write(
                f"| {cr.frames} at {cr.fps:g} Hz{' (clouds)' if cloud else ''} | {cr.expected} | "
                f"{cr.delivered} | {cr.lost} | "
                f"{len(cr.different)} | {cr.p50_ms:.1f} | {cr.p99_ms:.1f} | {cr.dropped} | "
                f"{st.get('camera_frames', 0)} | {cr.max_distance_difference:.2g} | "
                f"{cr.messages_checked - len(cr.cdr_mismatches)}/{cr.messages_checked} |\n"
            )
            for problem in (cr.different + cr.extra + cr.cdr_mismatches)[:5]:
                sys.stdout.write(f"    {problem}\n")
            sys.stdout.flush()
        if "--json" in args:
            from deixis.outputs import write_json

            write_json(Path(args[args.index("--json") + 1]), [c.to_dict() for c in camera_runs])
        return
    if "--frame-costs" in args:
        for n in (1, 4, 16):
            c = frame_cost(n)
            sys.stdout.write(
                f"{n} {'person' if n == 1 else 'people'}: {c['median_ms']:.2f} ms a frame, "
                f"{c['firing_median_ms']:.2f} ms when a gesture fires (medians of {c['frames']:.0f} frames)\n"
            )
        return
    runs = []
    sys.stdout.write(HEADER + "\n")
    sys.stdout.flush()
    for sc in scenarios(quick="--quick" in args):
        r = run_graph(sc)
        runs.append(r)
        sys.stdout.write(_row(r) + "\n")
        for problem in (r.different + r.extra + r.cdr_mismatches)[:5]:
            sys.stdout.write(f"    {problem}\n")
        sys.stdout.flush()
    if "--json" in args:
        path = Path(args[args.index("--json") + 1])
        from deixis.outputs import write_json

        write_json(path, [r.to_dict() for r in runs])


if __name__ == "__main__":  # pragma: no cover
    _main()
