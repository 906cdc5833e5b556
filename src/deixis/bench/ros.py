"""Benchmarks of the ROS 2 node (:mod:`deixis.ros`): end-to-end latency over a real DDS transport.

``ros.latency`` plays a simulated person pointing at two targets in turn as live TF at 30 Hz (real
time, restamped to now) into a :class:`~deixis.ros.node.PointingNode` spinning in its own thread,
and a reader on ``/deixis/resolution`` receives the JSON (the node writes it first, then the typed
messages: ``typed_ms`` is their cost). Latency is measured per gesture from the
moment the last TF message of the frame that completes the hold (the frame the gesture *fired* at)
was written, to the moment the reader has the resolution: TF deserialisation, grouping, the
recogniser, fusing the hold, the error model, JSON and the DDS hop. ``ros.latency_openni`` does the
same with one transform per message, as ``openni_tracker`` sends them (12 messages per frame).

Reference: a bare ``std_msgs/String`` hop of a resolution-sized JSON between a writer and a reader in
the same process, i.e. the transport's own floor; the ratio tells how much of the latency is deixis.
Everything runs in one process on the same domain (a random id in 100-200); two processes on one
host add the loopback network (not measured here).
"""

from __future__ import annotations

import random
import threading
import time
from typing import Any

import numpy as np

from deixis.bench import BenchContext, BenchResult

__all__ = ["BENCHMARKS", "measure_latency"]

_A = (2.0, 0.8, 0.8)
_B = (2.0, -0.8, 0.8)


def _script(n_gestures: int) -> Any:
    from deixis.gesture.synthetic import Segment, pointing_script

    script: list[Segment] = []
    for k in range(n_gestures):
        target, arm = (_A, "right") if k % 2 == 0 else (_B, "left")
        script += pointing_script(target, arm=arm, before=0.8, move=0.5, hold=1.2, after=0.5)
    return script


def _bare_hop(domain: int, text: str, n: int) -> float:
    """Median seconds of one String write -> read in this process."""
    from deixis.ros.tools import JsonListener, StringWriter

    times: list[float] = []
    with (
        JsonListener(domain, "/deixis/bench_hop") as listener,
        StringWriter(domain, "/deixis/bench_hop") as w,
    ):
        w.wait_for_subscribers(5.0)
        for _ in range(n):
            t0 = time.perf_counter()
            w.publish(text)
            got: list[Any] = []
            while not got:
                got = listener.receive(1.0)
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _frame_costs(domain: int, stream: Any, model: Any, cands: Any, resolver: Any) -> tuple[float, float]:
    """Seconds the node spends on an ordinary frame (median) and on the frames that fire (median).

    Publishing and spinning in turn in one thread, so no other thread takes the interpreter.
    """
    from deixis.ros.node import NodeConfig, PointingNode
    from deixis.ros.tools import TFPublisher

    ordinary: list[float] = []
    firing: list[float] = []
    with (
        PointingNode(model, cands, config=NodeConfig(domain=domain), resolver=resolver) as node,
        TFPublisher(domain) as pub,
    ):
        pub.wait_for_subscribers(5.0)
        for frame in stream.frames():
            pub.publish(frame.time, frame.people, stream.frame)
            t0 = time.perf_counter()
            out = node.spin_once(0.0)
            (firing if out else ordinary).append(time.perf_counter() - t0)
    return float(np.median(ordinary)), float(np.median(firing)) if firing else float("nan")


def _typed_cost(payload: dict[str, Any], model: Any, resolver: Any, n: int = 50) -> float:
    """Median seconds to build and serialise the typed messages of one resolution.

    PointingResult, PointStamped, MarkerArray, as the node does after writing the JSON.
    """
    from deixis.ros.results import marker_array, result_message, target_message
    from deixis.ros.session import Resolved

    res = Resolved(payload, frame="openni_depth_frame", stamp=float(payload.get("fired") or 0.0))
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        result_message(res).serialize()
        target = target_message(res)
        if target is not None:
            target.serialize()
        marker_array(res, model=model, up=(0.0, 0.0, 1.0), resolver=resolver).serialize()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure_latency(n_gestures: int = 4, *, per_joint: bool = False, seed: int = 0) -> dict[str, Any]:
    """Play ``n_gestures`` pointings as live TF into a node; returns latencies (s) and timings.

    Keys: ``latencies`` (per gesture received), ``in_node`` (the part until the node had written
    the resolution, per gesture), ``targets``, ``resolve_seconds`` (median time of resolving one
    fused gesture, in process), ``typed_seconds`` (building and serialising the typed messages of
    one resolution), ``hop_seconds`` (the bare DDS hop), ``frame_seconds`` and
    ``firing_frame_seconds`` (the node's work on an ordinary frame and on a frame that fires, one
    TFMessage per frame, measured in one thread), ``frames``, ``tf_messages``.
    """
    from deixis.gesture.pipeline import resolve_gesture
    from deixis.gesture.synthetic import scripted_stream
    from deixis.model import load_model
    from deixis.resolve.candidates import Candidates
    from deixis.resolve.decide import ResolverConfig
    from deixis.ros.node import NodeConfig, PointingNode
    from deixis.ros.tools import JsonListener, TFPublisher, play_stream

    domain = random.SystemRandom().randint(100, 200)
    # Stamped like a live sensor (play_stream restamps anyway; _frame_costs publishes these stamps).
    stream, _ = scripted_stream(_script(n_gestures), rate=30, start=time.time(), noise=0.002, rng=seed)
    stream = stream.transformed(np.eye(3), frame="openni_depth_frame")
    model = load_model("NI-Head-Hand")
    resolver = ResolverConfig(correction=False)
    cands = Candidates.from_points(["a", "b"], np.array([_A, _B]), labels=["red can", "blue can"])
    sent: dict[float, float] = {}
    published: list[float] = []

    def on_publish(role: str, _payload: Any) -> None:
        if role == "resolution":
            published.append(time.perf_counter())

    node = PointingNode(
        model, cands, config=NodeConfig(domain=domain), resolver=resolver, on_publish=on_publish
    )
    received: list[tuple[float, dict[str, Any]]] = []
    with node, JsonListener(domain) as listener, TFPublisher(domain) as pub:
        listener.wait_for_publishers(5.0)
        pub.wait_for_subscribers(5.0)
        spinner = threading.Thread(target=node.spin, daemon=True)
        spinner.start()

        def on_frame(stamp: float, _n: int) -> None:
            sent[stamp] = time.perf_counter()

        player = threading.Thread(
            target=play_stream, args=(stream, pub), kwargs={"per_joint": per_joint, "on_frame": on_frame}
        )
        player.start()
        deadline = time.monotonic() + stream.duration + 5.0
        while len(received) < n_gestures and time.monotonic() < deadline:
            for _, payload in listener.receive(0.2):
                if isinstance(payload.get("fired"), int | float):  # not a stray message on the domain
                    received.append((time.perf_counter(), payload))
        player.join()
        node.stop()
        spinner.join(5.0)
        frames, tf_messages = node.stats["frames"], node.stats["tf_messages"]
    stamps = np.array(sorted(sent))
    latencies, in_node = [], []
    for (t_recv, payload), t_pub in zip(received, published, strict=False):
        i = int(np.argmin(np.abs(stamps - float(payload["fired"]))))
        latencies.append(t_recv - sent[float(stamps[i])])
        in_node.append(t_pub - sent[float(stamps[i])])
    # The work the node does per gesture, without transport: resolve the fused pose.
    from deixis.gesture.recognizer import GestureRecognizer

    gestures = GestureRecognizer().detect(stream)
    t0 = time.perf_counter()
    for _ in range(20):
        for g in gestures:
            resolve_gesture(g, model, cands, config=resolver)
    resolve_s = (time.perf_counter() - t0) / (20 * max(1, len(gestures)))
    text = received[0][1] if received else {"decision": "none"}
    import json

    typed_s = _typed_cost(text, model, resolver)

    hop = _bare_hop(domain, json.dumps(text), 50)
    frame_s, firing_s = _frame_costs(domain, stream, model, cands, resolver)
    return {
        "frame_seconds": frame_s,
        "firing_frame_seconds": firing_s,
        "latencies": latencies,
        "in_node": in_node,
        "targets": [p.get("target") for _, p in received],
        "resolve_seconds": resolve_s,
        "typed_seconds": typed_s,
        "hop_seconds": hop,
        "frames": frames,
        "tf_messages": tf_messages,
    }


def _bench(ctx: BenchContext, per_joint: bool) -> BenchResult:
    n = 1 if ctx.quick else 6
    r = measure_latency(n, per_joint=per_joint, seed=ctx.seed)
    lat = np.asarray(r["latencies"], dtype=np.float64)
    if lat.size == 0:
        raise RuntimeError("the node published no resolution during the benchmark")
    style = "one transform per message (openni_tracker)" if per_joint else "one TFMessage per frame"
    extra: dict[str, float | str] = {}
    if np.isfinite(r["firing_frame_seconds"]):  # JSON output has no NaN
        extra["firing_frame_ms"] = float(r["firing_frame_seconds"] * 1e3)
    return BenchResult(
        name="ros.latency_openni" if per_joint else "ros.latency",
        description=(
            f"last TF message of the firing frame -> resolution received, {lat.size} gestures, 30 Hz TF, "
            f"{style}, in-process DDS"
        ),
        seconds=float(np.median(lat)),
        reference_seconds=float(r["hop_seconds"]),
        reference="a bare std_msgs/String DDS hop of the same JSON, same process",
        extra={
            "max_ms": float(lat.max() * 1e3),
            "median_ms": float(np.median(lat) * 1e3),
            "in_node_median_ms": float(np.median(r["in_node"]) * 1e3),
            "resolve_ms": float(r["resolve_seconds"] * 1e3),
            "typed_ms": float(r["typed_seconds"] * 1e3),
            "frame_ms": float(r["frame_seconds"] * 1e3),
            "hop_ms": float(r["hop_seconds"] * 1e3),
            "gestures": float(lat.size),
            "correct": float(sum(t == ("a" if k % 2 == 0 else "b") for k, t in enumerate(r["targets"]))),
            "tf_messages": float(r["tf_messages"]),
            **extra,
        },
    )


def latency(ctx: BenchContext) -> BenchResult:
    """End-to-end latency of the node, one TFMessage per skeleton frame."""
    return _bench(ctx, per_joint=False)


def latency_openni(ctx: BenchContext) -> BenchResult:
    """End-to-end latency of the node, one transform per TF message (openni_tracker)."""
    return _bench(ctx, per_joint=True)


BENCHMARKS = {"ros.latency": latency, "ros.latency_openni": latency_openni}


def _main(argv: list[str] | None = None) -> None:  # pragma: no cover - a command-line entry
    """``python -m deixis.bench.ros [--quick]``: run both benchmarks and print one line each."""
    import sys

    from deixis.bench import pin_single_thread

    pin_single_thread()
    args = sys.argv[1:] if argv is None else argv
    ctx = BenchContext(quick="--quick" in args)
    for fn in BENCHMARKS.values():
        r = fn(ctx)
        extra = ", ".join(f"{k} {v:.3g}" for k, v in r.extra.items() if isinstance(v, float))
        sys.stdout.write(f"{r.name}: median {r.seconds * 1e3:.2f} ms ({r.description}); {extra}\n")


if __name__ == "__main__":  # pragma: no cover
    _main()
