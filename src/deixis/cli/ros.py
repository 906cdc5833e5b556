"""``deixis ros``: the pointing node on a ROS 2 graph (Cyclone DDS), and tools to test it without a robot.

``deixis ros run`` resolves live pointing from skeleton TF and publishes JSON on ``/deixis/resolution``;
``deixis ros echo`` prints what is published there; ``deixis ros play REC`` publishes a recording's
skeleton as TF at its original rate; ``deixis ros request`` sends the paper's request. See
``docs/ROS.md``.
"""

from __future__ import annotations

import math
from datetime import datetime
from pathlib import Path
from typing import Annotated, Any

import typer

from deixis.cli.options import choice

__all__ = ["register"]

_DOMAIN_HELP = "DDS domain id (ROS_DOMAIN_ID)."


def _describe(payload: dict[str, Any]) -> str:
    """One line for a resolution (rich markup).

    Every value from the payload is escaped, so ids and labels from the network print as they are and cannot
    break the markup.
    """
    from rich.markup import escape

    def text(value: Any) -> str:
        return escape(str(value))

    decision = str(payload.get("decision"))
    colour = {"unique": "green", "ambiguous": "yellow", "none": "red"}.get(decision, "white")
    fired = payload.get("fired")
    if payload.get("person") is not None and isinstance(fired, int | float) and math.isfinite(fired):
        when = (  # wall-clock stamps as a time of day, recording clocks as seconds
            datetime.fromtimestamp(fired).strftime("%H:%M:%S.%f")[:-4]
            if 1e9 < fired < 1e11
            else f"{fired:.2f} s"
        )
        who = f"person {text(payload['person'])} {text(payload.get('arm'))} arm at {when}"
    else:
        who = "request"
    line = f"{who}: [{colour}]{text(decision)}[/{colour}]"
    ambiguous = payload.get("ambiguous")
    if payload.get("target"):
        line += f" -> [bold]{text(payload['target'])}[/bold]"
    elif isinstance(ambiguous, list) and ambiguous:
        line += f" among {text(', '.join(map(str, ambiguous)))}"
    if payload.get("note"):
        line += f" ({text(payload['note'])})"
    if payload.get("question"):
        line += f'\n  [bold yellow]"{text(payload["question"])}"[/bold yellow]'
    return line


def _rejections(rejected: dict[str, dict[str, int]]) -> str:
    """``tf: non-finite 3; objects: bad JSON 1`` (plain text)."""
    return "; ".join(
        f"{topic}: " + ", ".join(f"{reason} {n}" for reason, n in sorted(reasons.items()))
        for topic, reasons in rejected.items()
    )


def _run_parameters() -> dict[str, Any]:
    """The parameters of ``deixis ros run`` (a params file's names): option name -> (python name, Param)."""
    from deixis.gesture.recognizer import GestureConfig
    from deixis.resolve.decide import ResolverConfig
    from deixis.ros.camera import CameraConfig
    from deixis.ros.dds import check_domain
    from deixis.ros.messages import dds_topic
    from deixis.ros.params import Param
    from deixis.ros.session import SessionConfig
    from deixis.skeleton.trackers import get_tracker

    def positive(value: float) -> None:
        if not value > 0:
            raise ValueError(f"must be positive, got {value!r}")

    def at_least_zero(value: float) -> None:
        if not value >= 0:
            raise ValueError(f"must be at least 0, got {value!r}")

    def one_of(*choices: str) -> Any:
        def check(value: str) -> None:
            if value not in choices:
                raise ValueError(f"expected one of {', '.join(choices)}, got {value!r}")

        return check

    def frame(value: str) -> None:
        SessionConfig(target_frame=value)

    def up(value: str) -> None:
        SessionConfig(up=tuple(float(v) for v in value.split(",")))  # type: ignore[arg-type]

    def at_least_one(value: int) -> None:
        if value < 1:
            raise ValueError(f"must be at least 1, got {value}")

    return {
        "targets": ("targets", Param("path")),
        "objects": ("objects", Param("path")),
        "model": ("model", Param("str")),
        "ray": ("ray", Param("str")),
        "domain": ("domain", Param("int", check_domain)),
        "tf_topic": ("tf_topic", Param("str", dds_topic)),
        "target_frame": ("target_frame", Param("str", frame)),
        "candidates_frame": ("candidates_frame", Param("str", frame)),
        "transform_timeout": ("transform_timeout", Param("float", at_least_zero)),
        "tracker": ("tracker", Param("str", get_tracker)),
        "mirrored": ("mirrored", Param("bool")),
        "prefix": ("prefix", Param("str")),
        "on_request": ("on_request", Param("bool")),
        "window": ("window", Param("float", lambda v: GestureConfig(window=v))),
        "trigger": ("trigger", Param("str", one_of("fired", "final"))),
        "hold_time": ("hold_time", Param("float", lambda v: GestureConfig(hold_time=v))),
        "up": ("up", Param("vector", up)),
        "no_correction": ("no_correction", Param("bool")),
        "d_thresh": ("d_thresh", Param("float", positive)),
        "rule": ("rule", Param("str", lambda v: ResolverConfig(rule=v))),
        "ratio": ("ratio", Param("float", lambda v: ResolverConfig(ratio=v))),
        "duration": ("duration", Param("float", at_least_zero)),
        "count": ("count", Param("int", at_least_one)),
        "json": ("json_out", Param("bool")),
        "stats": ("stats", Param("path")),
        "camera": ("camera", Param("bool")),
        "color_topic": ("color_topic", Param("str", dds_topic)),
        "depth_topic": ("depth_topic", Param("str", dds_topic)),
        "camera_info_topic": ("camera_info_topic", Param("str", dds_topic)),
        "cloud_topic": ("cloud_topic", Param("str", dds_topic)),
        "camera_reliable": ("camera_reliable", Param("bool")),
        "camera_queue": ("camera_queue", Param("int", lambda v: CameraConfig(queue=v, skeleton="tf"))),
        "slop": ("slop", Param("float", lambda v: CameraConfig(slop=v, skeleton="tf"))),
        "skeleton": ("skeleton", Param("str", one_of("camera", "tf"))),
        "pose_model": ("pose_model", Param("path")),
        "sensor": ("sensor", Param("str", one_of("kinect", "realsense"))),
    }


def _node_stats(node: Any) -> dict[str, Any]:
    """What ``deixis ros run --stats`` writes: the session's counters, rejections, the TF backlog's peak."""
    return {
        "stats": dict(node.stats),
        "rejected": {topic: dict(reasons) for topic, reasons in node.rejected.items()},
        "backlog_peak": int(node.backlog_peak),
        "errors": list(node.errors),
    }


def _camera_config(opts: dict[str, Any], config: Any) -> Any:
    """The node's :class:`~deixis.ros.camera.CameraConfig` from ``deixis ros run``'s options, or None."""
    from deixis.errors import InputError
    from deixis.pose.mediapipe import default_model_path, missing_model_message

    names = ("color_topic", "depth_topic", "camera_info_topic", "cloud_topic")
    topics = {k: opts[k] for k in names if opts[k] is not None}
    if opts["cloud_topic"] is not None and len(topics) > 1:
        raise InputError("--cloud-topic replaces the image topics: give one or the other")
    if not (opts["camera"] or topics):
        if opts["camera_reliable"]:
            raise InputError("--camera-reliable is for the camera: add --camera")
        for name in ("skeleton", "pose_model", "sensor"):
            if opts[name] is not None:
                raise InputError(f"--{name.replace('_', '-')} is for the camera: add --camera")
        return None
    skeleton = opts["skeleton"] or "camera"
    path = None
    if skeleton == "camera":
        path = opts["pose_model"] or default_model_path()
        if path is None:
            raise InputError(missing_model_message("--pose-model"))
        if not Path(path).is_file():
            raise InputError(f"--pose-model: {path}: no such file")
    renamed = {"camera_info_topic": "info_topic"}
    return config(
        **{renamed.get(k, k): v for k, v in topics.items()},
        slop=opts["slop"],
        reliable=opts["camera_reliable"],
        queue=opts["camera_queue"],
        skeleton=skeleton,
        pose_model=None if path is None else str(path),
        sensor=opts["sensor"],
    )


def _params_from_file(ctx: typer.Context, path: Path, node_name: str, namespace: str) -> dict[str, Any]:
    """The options a params file sets that the command line (or the environment) did not."""
    from deixis.ros.params import read_params_file

    table = _run_parameters()
    values = read_params_file(
        path, {k: spec for k, (_, spec) in table.items()}, node_name=node_name, namespace=namespace
    )
    out: dict[str, Any] = {}
    for name, value in values.items():
        python_name = table[name][0]
        source = ctx.get_parameter_source(python_name)  # click's ParameterSource (typer vendors click)
        if source is not None and source.name in ("COMMANDLINE", "ENVIRONMENT"):
            continue
        out[python_name] = Path(value) if table[name][1].kind == "path" else value
    return out


def _send_text(domain: int, topic: str, text: str, wait: float) -> None:
    """Publish one ``std_msgs/String`` once a node subscribes (a one-line error if none does)."""
    from deixis.errors import DeixisError
    from deixis.ros.tools import StringWriter

    with StringWriter(domain, topic) as writer:
        if not writer.wait_for_subscribers(wait):
            raise DeixisError(f"no node subscribes to {topic} on domain {domain} (waited {wait:g} s)")
        writer.publish(text)
        # Reliable delivery is asynchronous: give the reader its sample before leaving the domain.
        writer.wait_for_acknowledgments(wait)


def register(app: typer.Typer) -> None:
    """Add the ``deixis ros`` group (the node, and the tools that test it over DDS) to ``app``."""
    ros_app = typer.Typer(
        help="Run deixis on a ROS 2 graph over DDS (no ROS 2 install needed) and test it.",
        no_args_is_help=True,
    )
    app.add_typer(ros_app, name="ros")

    @ros_app.command("run")
    def run_cmd(
        ctx: typer.Context,
        targets: Annotated[
            Path | None,
            typer.Option("--targets", "-t", help="Point targets CSV: id,x,y,z[,label].", dir_okay=False),
        ] = None,
        objects: Annotated[
            Path | None,
            typer.Option(
                "--objects", help="Object cloud with per-point ids (.npz, .ply, .pcd).", dir_okay=False
            ),
        ] = None,
        model: Annotated[
            str | None,
            typer.Option(help="Preset (NI-Elbow-Hand, NI-Head-Hand/T2...) or model JSON. Default: NI-<ray>."),
        ] = None,
        ray: Annotated[
            str | None, typer.Option(help="Ray: elbow-hand (default) or head-hand (picks the preset).")
        ] = None,
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        tf_topic: Annotated[
            str, typer.Option("--tf-topic", help="TF topic with the skeleton frames.")
        ] = "/tf",
        target_frame: Annotated[
            str | None,
            typer.Option(
                "--target-frame",
                help="Frame to answer in (base_link, map); the TF tree transforms skeletons into it. "
                "Default: the skeleton's frame.",
            ),
        ] = None,
        candidates_frame: Annotated[
            str | None,
            typer.Option(
                "--candidates-frame", help="Frame of --targets/--objects (default: the frame answered in)."
            ),
        ] = None,
        transform_timeout: Annotated[
            float,
            typer.Option(
                "--transform-timeout", help="Seconds a skeleton frame waits for its transform, then dropped."
            ),
        ] = 0.5,
        tracker: Annotated[
            str, typer.Option(help="Joint names of the TF frames: openni (openni_tracker), deixis, ...")
        ] = "openni",
        mirrored: Annotated[
            bool | None,
            typer.Option(
                "--mirrored/--no-mirrored", help="Swap left/right names (default: the tracker's; openni is)."
            ),
        ] = None,
        prefix: Annotated[
            str, typer.Option(help="Prefix of the skeleton child frames, removed before <joint>_<user>.")
        ] = "",
        on_request: Annotated[
            bool,
            typer.Option(
                "--on-request", help="Answer only the first gesture within --window s of a /deixis/request."
            ),
        ] = False,
        window: Annotated[float, typer.Option(help="The request window T (s); the paper's is 30.")] = 30.0,
        trigger: Annotated[
            str,
            typer.Option(help="fired: answer when the hold is established; final: when it has ended."),
        ] = "fired",
        hold_time: Annotated[
            float, typer.Option("--hold-time", help="Delta t_g (s): how long a gesture must hold.")
        ] = 0.5,
        up: Annotated[
            str | None,
            typer.Option(help="Up vector of the frame answered in, e.g. 0,0,1 (default: from the frame)."),
        ] = None,
        no_correction: Annotated[
            bool, typer.Option("--no-correction", help="Do not subtract the mean error.")
        ] = False,
        d_thresh: Annotated[
            float, typer.Option("--d-thresh", help="Reject candidates with D above this.")
        ] = 2.0,
        rule: Annotated[str, typer.Option(help="Ambiguity rule: ratio, threshold or probability.")] = "ratio",
        ratio: Annotated[float, typer.Option(help="Ratio test: ambiguous when D1/D2 exceeds this.")] = 0.5,
        node_name: Annotated[
            str, typer.Option("--node-name", help="ROS 2 node name (ros2 node list shows it).")
        ] = "deixis",
        namespace: Annotated[str, typer.Option(help="ROS 2 node namespace.")] = "/",
        params_file: Annotated[
            Path | None,
            typer.Option(
                "--params-file",
                help="ROS 2 parameters YAML (<node>: ros__parameters: ...); the options' names, "
                "options on the command line win.",
                dir_okay=False,
            ),
        ] = None,
        duration: Annotated[
            float | None, typer.Option(help="Stop after this many seconds (default: until Ctrl-C).")
        ] = None,
        count: Annotated[
            int | None, typer.Option(help="Stop after publishing this many resolutions.")
        ] = None,
        json_out: Annotated[
            bool, typer.Option("--json", help="Print each resolution as a JSON line.")
        ] = False,
        stats: Annotated[
            Path | None,
            typer.Option(
                "--stats",
                help="When the node stops (also on Ctrl-C), write its counters and rejections there (JSON).",
                dir_okay=False,
            ),
        ] = None,
        camera: Annotated[
            bool,
            typer.Option(
                "--camera",
                help="Read a ROS 2 camera too (colour, aligned depth, camera info; RealSense's topic names "
                "unless given) and run deixis run's RGB-D pipeline on it.",
            ),
        ] = False,
        color_topic: Annotated[
            str | None, typer.Option("--color-topic", help="Colour Image topic (implies --camera).")
        ] = None,
        depth_topic: Annotated[
            str | None,
            typer.Option(
                "--depth-topic", help="Aligned depth Image topic, 16UC1 mm or 32FC1 m (implies --camera)."
            ),
        ] = None,
        camera_info_topic: Annotated[
            str | None,
            typer.Option(
                "--camera-info-topic", help="The colour camera's CameraInfo topic (implies --camera)."
            ),
        ] = None,
        cloud_topic: Annotated[
            str | None,
            typer.Option(
                "--cloud-topic",
                help="Read an organised PointCloud2 (x, y, z, optional rgb; optical frame) there instead of "
                "the image topics (implies --camera).",
            ),
        ] = None,
        camera_reliable: Annotated[
            bool,
            typer.Option(
                "--camera-reliable",
                help="Read the camera reliably (its driver's QoS must be reliable), not best effort: for "
                "point clouds between processes.",
            ),
        ] = False,
        camera_queue: Annotated[
            int,
            typer.Option(
                "--camera-queue",
                help="Frames that wait for the pipeline at most (1: the latest only; more: a replay that "
                "must see every frame).",
            ),
        ] = 1,
        slop: Annotated[
            float, typer.Option(help="Seconds a colour and a depth stamp may differ to be paired.")
        ] = 0.02,
        skeleton: Annotated[
            str | None,
            typer.Option(
                parser=choice("camera", "tf"),
                metavar="camera|tf",
                help="Where the person comes from: camera (MediaPipe on the colour image; the default with "
                "a camera) or tf (skeleton TF; the camera gives the objects only).",
            ),
        ] = None,
        pose_model: Annotated[
            Path | None,
            typer.Option(
                "--pose-model",
                help="MediaPipe pose_landmarker .task file, for --skeleton camera (or $DEIXIS_POSE_MODEL).",
                dir_okay=False,
            ),
        ] = None,
        sensor: Annotated[
            str | None,
            typer.Option(
                parser=choice("kinect", "realsense"),
                metavar="kinect|realsense",
                help="Segmentation preset of the camera (default: inferred from its intrinsics).",
            ),
        ] = None,
    ) -> None:
        """Resolve live pointing gestures from skeleton TF, or from a camera.

        Publish them on /deixis/resolution (JSON), /deixis/result (deixis_msgs/PointingResult), /deixis/target
        and /deixis/markers (RViz).
        """
        from rich.console import Console
        from rich.markup import escape

        from deixis.cli.common import echo_json, model_for, parse_vector
        from deixis.errors import InputError
        from deixis.gesture.recognizer import GestureConfig
        from deixis.outputs import check_output, write_json
        from deixis.perception.io import read_object_cloud
        from deixis.resolve.decide import ResolverConfig
        from deixis.resolve.io import read_targets_csv
        from deixis.ros.camera import CameraConfig
        from deixis.ros.node import NodeConfig, PointingNode, check_node_name

        opts = dict(ctx.params)
        check_node_name(node_name, namespace)
        if params_file is not None:
            opts.update(_params_from_file(ctx, params_file, node_name, namespace))
        targets, objects = opts["targets"], opts["objects"]
        if targets is not None and objects is not None:
            raise InputError("give at most one of --targets and --objects (or neither, for /deixis/objects)")
        pm = model_for(opts["ray"], opts["model"])
        cands = None
        if targets is not None:
            cands = read_targets_csv(targets)
        elif objects is not None:
            cands = read_object_cloud(objects)
        up_vec = parse_vector(opts["up"], "--up") if opts["up"] is not None else None
        config = NodeConfig(
            domain=opts["domain"],
            tf_topic=opts["tf_topic"],
            target_frame=opts["target_frame"],
            candidates_frame=opts["candidates_frame"],
            transform_timeout=opts["transform_timeout"],
            listen="request" if opts["on_request"] else "always",
            trigger=opts["trigger"],
            tracker=opts["tracker"],
            mirrored=opts["mirrored"],
            frame_prefix=opts["prefix"],
            up=None if up_vec is None else (float(up_vec[0]), float(up_vec[1]), float(up_vec[2])),
            node_name=node_name,
            namespace=namespace,
        )
        resolver = ResolverConfig(
            d_thresh=opts["d_thresh"],
            rule=opts["rule"],
            ratio=opts["ratio"],
            correction=not opts["no_correction"],
        )
        window = opts["window"]
        gesture = GestureConfig(window=window, hold_time=opts["hold_time"])
        camera_cfg = _camera_config(opts, CameraConfig)
        out = Console(highlight=False)
        err = Console(stderr=True, highlight=False)
        json_out, count = opts["json_out"], opts["count"]

        if count is not None and count < 1:
            raise InputError(f"--count must be at least 1, got {count}")
        stats_path = opts["stats"]
        if stats_path is not None:
            check_output(
                stats_path, option="--stats", inputs=[p for p in (targets, objects, params_file) if p]
            )
        published = 0

        def on_publish(role: str, payload: Any) -> None:
            nonlocal published
            if role == "resolution":
                if json_out:
                    echo_json(payload)
                else:
                    out.print(_describe(payload))
                published += 1
                if count is not None and published >= count:
                    node.stop()
            elif role == "error":  # one clipped line from the node; escaped: it quotes network text
                err.print(f"[yellow]warning:[/yellow] {escape(str(payload))}", soft_wrap=True)
            elif role == "camera":
                err.print(f"deixis: {escape(str(payload))}", soft_wrap=True)

        with PointingNode(
            pm,
            cands,
            config=config,
            gesture=gesture,
            resolver=resolver,
            on_publish=on_publish,
            camera=camera_cfg,
        ) as node:
            if not json_out:
                what = f"{len(cands)} candidates" if cands is not None else "candidates from /deixis/objects"
                mode = f"on request (T = {window:g} s)" if opts["on_request"] else "always listening"
                frame = opts["target_frame"] or "the skeleton's frame"
                if camera_cfg is not None:
                    inputs = (
                        camera_cfg.cloud_topic
                        or f"{camera_cfg.color_topic} + {camera_cfg.depth_topic} + {camera_cfg.info_topic}"
                    )
                    err.print(
                        escape(
                            f"camera: {inputs} (slop {camera_cfg.slop:g} s); the person from "
                            f"{'MediaPipe on the colour image' if camera_cfg.skeleton == 'camera' else 'TF'}"
                        ),
                        soft_wrap=True,
                    )
                err.print(
                    escape(
                        f"deixis node {config.namespace.rstrip('/')}/{config.node_name} on domain "
                        f"{config.domain}: {config.tf_topic} -> /deixis/result, /deixis/resolution, in "
                        f"{frame}; {pm.rays[0]} ({opts['model'] or 'its preset'}), {what}, {mode}, "
                        f"trigger {config.trigger}"
                    ),
                    soft_wrap=True,
                )
            try:
                node.spin(opts["duration"])
            finally:
                if stats_path is not None:
                    write_json(stats_path, _node_stats(node))
            if not json_out:
                s = node.stats
                err.print(
                    f"{s['tf_messages']} TF messages, {s['frames']} frames, {s['gestures']} gestures, "
                    f"{s['resolutions']} published"
                )
                if camera_cfg is not None:
                    err.print(
                        f"camera: {s['camera_frames']} frames processed, {s['camera_dropped']} dropped while "
                        f"the pipeline was busy, {s['camera_unpaired']} images unpaired"
                    )
                if node.rejected:
                    err.print(f"{s['bad_messages']} inputs rejected ({escape(_rejections(node.rejected))})")

    @ros_app.command("echo")
    def echo_cmd(
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        topic: Annotated[str, typer.Option(help="String topic to print.")] = "/deixis/resolution",
        question: Annotated[bool, typer.Option("--question", help="Also print /deixis/question.")] = False,
        count: Annotated[int | None, typer.Option(help="Stop after this many messages.")] = None,
        duration: Annotated[
            float | None, typer.Option(help="Stop after this many seconds (default: until Ctrl-C).")
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print each message as a JSON line.")] = False,
    ) -> None:
        """Print the resolutions (JSON strings) the node publishes."""
        import time

        from rich.console import Console
        from rich.markup import escape

        from deixis.cli.common import echo_json
        from deixis.errors import InputError
        from deixis.ros.tools import JsonListener

        if count is not None and count < 1:
            raise InputError(f"--count must be at least 1, got {count}")
        topics = [topic] + (["/deixis/question"] if question else [])
        out = Console(highlight=False)
        deadline = None if duration is None else time.monotonic() + duration
        seen = 0
        with JsonListener(domain, topics) as listener:
            while count is None or seen < count:
                left = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
                if left <= 0:
                    break
                for name, payload in listener.receive(left):
                    if json_out:
                        echo_json(payload if name == topic else {"topic": name, **payload})
                    elif "decision" in payload:
                        out.print(_describe(payload))
                    else:
                        out.print(f"{escape(name)}: {escape(str(payload.get('data', payload)))}")
                    seen += 1
                    if count is not None and seen >= count:
                        break

    @ros_app.command("play")
    def play_cmd(
        recording: Annotated[
            Path, typer.Argument(help="A skeleton recording (CSV, JSONL, ROS bag, MCAP, Azure JSON).")
        ],
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        tf_topic: Annotated[str, typer.Option("--tf-topic", help="TF topic to publish on.")] = "/tf",
        speed: Annotated[
            float, typer.Option(help="Playback speed (pacing only; stamps keep their spacing).")
        ] = 1.0,
        keep_stamps: Annotated[
            bool, typer.Option("--keep-stamps", help="Keep the recording's stamps (default: restamp to now).")
        ] = False,
        per_joint: Annotated[
            bool, typer.Option("--per-joint", help="One transform per message, as openni_tracker sends.")
        ] = False,
        names: Annotated[
            str, typer.Option(help="openni (openni_tracker's 15 joints, NITE-mirrored) or deixis (all).")
        ] = "openni",
        wait: Annotated[
            float, typer.Option(help="Seconds to wait for a TF subscriber before playing (0: do not wait).")
        ] = 2.0,
        fmt: Annotated[
            str | None, typer.Option("--format", help="Recording format, if not from the extension.")
        ] = None,
        start_offset: Annotated[
            float,
            typer.Option(
                "--start-offset", help="Start this many seconds into the recording (as ros2 bag play)."
            ),
        ] = 0.0,
        json_out: Annotated[
            bool,
            typer.Option(
                "--json",
                help="Print a JSON line per frame sent: frame, time (the recording's), stamp, sent "
                "(the wall clock after its last message went out), messages.",
            ),
        ] = False,
    ) -> None:
        """Publish a recording's skeleton as live TF, to test a node without a robot."""
        import time

        from rich.console import Console

        from deixis.cli.common import echo_json
        from deixis.errors import InputError
        from deixis.ros.tools import TFPublisher, play_stream
        from deixis.skeleton.readers import read_skeleton

        if names not in ("openni", "deixis"):
            raise InputError(f"--names must be openni or deixis, got {names!r}")
        if not (math.isfinite(start_offset) and start_offset >= 0):
            raise InputError(f"--start-offset must be a number of seconds >= 0, got {start_offset}")
        stream = read_skeleton(recording, format=fmt)
        if start_offset > 0:
            rest = stream.between(stream.start + start_offset, None)
            if not rest.n_samples:
                raise InputError(
                    f"{recording}: --start-offset {start_offset:g} s is past the recording's end "
                    f"({stream.duration:.3f} s)"
                )
            stream = rest
        err = Console(stderr=True, highlight=False)
        times = iter([f.time for f in stream.frames()])
        count = 0

        def on_frame(stamp: float, messages: int) -> None:
            nonlocal count
            sent = time.time()
            echo_json(
                {"frame": count, "time": next(times), "stamp": stamp, "sent": sent, "messages": messages}
            )
            count += 1

        with TFPublisher(domain, tf_topic, names=names) as pub:  # type: ignore[arg-type]
            if wait > 0 and not pub.wait_for_subscribers(wait):
                err.print(f"[yellow]warning:[/yellow] nobody subscribes to {tf_topic} on domain {domain}")
            sent = play_stream(
                stream,
                pub,
                speed=speed,
                restamp=not keep_stamps,
                per_joint=per_joint,
                on_frame=on_frame if json_out else None,
            )
        err.print(f"{recording}: {len(stream)} frames, {sent} TF messages on {tf_topic}")

    @ros_app.command("play-rgbd")
    def play_rgbd_cmd(
        source: Annotated[
            Path,
            typer.Argument(help="Folder with color/ and depth/ PNGs (as deixis run reads), or a ROS bag."),
        ],
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        fps: Annotated[
            float | None,
            typer.Option(help="Frame rate of a folder without times.csv (default 30, as deixis run)."),
        ] = None,
        speed: Annotated[
            float, typer.Option(help="Playback speed (pacing only; stamps keep their spacing).")
        ] = 1.0,
        max_frames: Annotated[
            int | None, typer.Option("--max-frames", help="Stop after this many frames.")
        ] = None,
        color_topic: Annotated[
            str, typer.Option("--color-topic", help="Colour Image topic.")
        ] = "/camera/color/image_raw",
        depth_topic: Annotated[
            str, typer.Option("--depth-topic", help="Aligned depth Image topic.")
        ] = "/camera/aligned_depth_to_color/image_raw",
        camera_info_topic: Annotated[
            str, typer.Option("--camera-info-topic", help="CameraInfo topic.")
        ] = "/camera/color/camera_info",
        frame_id: Annotated[
            str, typer.Option("--frame-id", help="The images' frame (an optical frame, REP 103).")
        ] = "camera_color_optical_frame",
        cloud_topic: Annotated[
            str | None,
            typer.Option(
                "--cloud-topic",
                help="Publish each frame as an organised PointCloud2 (x, y, z, rgb) there instead of images.",
            ),
        ] = None,
        wait: Annotated[
            float, typer.Option(help="Seconds to wait for a subscriber before playing (0: do not wait).")
        ] = 2.0,
        lead: Annotated[
            float,
            typer.Option(
                help="Publish the camera info this many seconds before the first frame (0: with it)."
            ),
        ] = 1.0,
        json_out: Annotated[
            bool,
            typer.Option(
                "--json",
                help="Print a JSON line per frame sent: frame (its name), index, time (the source's), stamp "
                "(ns, as sent), sent (the wall clock once it went out).",
            ),
        ] = False,
    ) -> None:
        """Publish RGB-D frames as a ROS 2 camera driver does (Image, aligned depth, CameraInfo)."""
        import itertools
        import time

        from rich.console import Console

        from deixis.cli.common import echo_json
        from deixis.errors import InputError
        from deixis.rgbd.sources import RGBDSource, open_rgbd
        from deixis.ros.tools import CameraPublisher, play_rgbd

        if not (math.isfinite(speed) and speed > 0):
            raise InputError(f"--speed must be positive, got {speed}")
        if max_frames is not None and max_frames < 1:
            raise InputError(f"--max-frames must be at least 1, got {max_frames}")
        src = open_rgbd(source, fps=fps)
        err = Console(stderr=True, highlight=False)
        for note in src.notes:
            err.print(f"deixis: note: {note}", soft_wrap=True, markup=False)
        if max_frames is not None:
            src = RGBDSource(
                src.intrinsics, itertools.islice(src.frames, max_frames), src.n_frames, src.description
            )
        index = 0

        def on_frame(stamp: int, frame: Any) -> None:
            nonlocal index
            sent = time.time()
            echo_json({"frame": frame.name, "index": index, "time": frame.time, "stamp": stamp, "sent": sent})
            index += 1

        with CameraPublisher(
            domain,
            color_topic=color_topic,
            depth_topic=depth_topic,
            info_topic=camera_info_topic,
            frame_id=frame_id,
            cloud_topic=cloud_topic,
        ) as pub:
            if wait > 0 and not pub.wait_for_subscribers(wait):
                first = cloud_topic or color_topic
                err.print(f"[yellow]warning:[/yellow] nobody subscribes to {first} on domain {domain}")
            n = play_rgbd(src, pub, speed=speed, on_frame=on_frame if json_out else None, lead=lead)
        on = cloud_topic or f"{color_topic}, {depth_topic}, {camera_info_topic}"
        err.print(f"{source}: {n} frames on {on}", markup=False)

    @ros_app.command("record")
    def record_cmd(
        output: Annotated[
            Path,
            typer.Argument(
                help="The bag folder to write: OUT/metadata.yaml and OUT/OUT.mcap (rosbag2, MCAP)."
            ),
        ],
        topic: Annotated[
            list[str] | None,
            typer.Option(
                "--topic",
                help="A topic to record (repeat it); default: the node's outputs. Known: /deixis/result, "
                "/deixis/target, /deixis/markers, /deixis/resolution, /deixis/question, /tf, /tf_static, "
                "/deixis/request, /deixis/objects, /deixis/answer.",
            ),
        ] = None,
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        duration: Annotated[
            float | None, typer.Option(help="Stop after this many seconds (default: until Ctrl-C).")
        ] = None,
        count: Annotated[
            int | None, typer.Option(help="Stop after this many messages on the first topic.")
        ] = None,
    ) -> None:
        """Record the node's outputs (or other topics) as a ROS 2 bag with MCAP storage, as ros2 bag record.

        Ctrl-C, SIGTERM, --duration or --count end the recording; the bag is complete in each case.
        """
        import os
        import signal
        import threading
        import time

        from rich.console import Console

        from deixis.errors import InputError
        from deixis.ros.bag import OUTPUT_TOPICS, BagRecorder

        if count is not None and count < 1:
            raise InputError(f"--count must be at least 1, got {count}")
        if duration is not None and not (math.isfinite(duration) and duration >= 0):
            raise InputError(f"--duration must be a number of seconds >= 0, got {duration}")
        topics = tuple(topic) if topic else OUTPUT_TOPICS
        err = Console(stderr=True, highlight=False)
        # Ctrl-C and SIGTERM are a recorder's usual end: they stop it between two messages (never in
        # the middle of writing one), the bag is finished, and then the signal goes to the handler that
        # was there before (deixis' own: exit 130 or 143, as for every command).
        stop = threading.Event()
        caught: list[int] = []

        def on_signal(signum: int, _frame: object) -> None:
            caught.append(signum)
            stop.set()

        previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(sig) is not signal.SIG_IGN:  # an ignored SIGINT stays ignored
                    previous[sig] = signal.signal(sig, on_signal)
        try:
            with BagRecorder(output, domain, topics) as rec:
                err.print(
                    f"recording {', '.join(rec.topics)} on domain {domain} into {output}", soft_wrap=True
                )
                deadline = None if duration is None else time.monotonic() + duration
                while not stop.is_set() and (count is None or rec.counts[rec.topics[0]] < count):
                    left = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
                    if left <= 0:
                        break
                    rec.spin_once(left)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        total = sum(rec.counts.values())
        detail = ", ".join(f"{t} {n}" for t, n in rec.counts.items())
        err.print(f"{output}: {total} messages ({detail})", soft_wrap=True)
        if caught:
            os.kill(os.getpid(), caught[0])

    @ros_app.command("request")
    def request_cmd(
        payload: Annotated[str, typer.Argument(help="Request text (echoed back in the resolution).")] = "",
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        topic: Annotated[str, typer.Option(help="Request topic.")] = "/deixis/request",
        window: Annotated[
            float | None, typer.Option(help="Window T (s) for this request (default: the node's).")
        ] = None,
        wait: Annotated[float, typer.Option(help="Seconds to wait for the node to subscribe.")] = 2.0,
    ) -> None:
        """Send the paper's request: the node answers the first pointing gesture in the next T seconds."""
        import json

        from deixis.errors import InputError

        text = payload
        if window is not None:
            if not window > 0:
                raise InputError(f"--window must be positive, got {window}")
            text = json.dumps({"window": window, "request": payload})
        _send_text(domain, topic, text, wait)

    @ros_app.command("objects")
    def objects_cmd(
        source: Annotated[
            Path,
            typer.Argument(
                help="Candidates: an objects message (.json), point targets (.csv: id,x,y,z[,label]) or "
                "an object cloud with per-point ids (.npz, .ply, .pcd).",
                dir_okay=False,
            ),
        ],
        frame: Annotated[
            str | None,
            typer.Option(help="Their frame_id (any frame of the TF tree; default: the node's frame)."),
        ] = None,
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        topic: Annotated[str, typer.Option(help="Objects topic.")] = "/deixis/objects",
        wait: Annotated[float, typer.Option(help="Seconds to wait for the node to subscribe.")] = 2.0,
    ) -> None:
        """Replace the node's candidates: publish a file's objects on /deixis/objects (checked first)."""
        from deixis.errors import DataFormatError, InputError
        from deixis.parsing import read_text
        from deixis.perception.io import read_object_cloud
        from deixis.resolve.io import read_targets_csv
        from deixis.ros.session import MAX_OBJECTS_BYTES, SessionConfig, objects_json, parse_objects

        if frame is not None:
            frame = SessionConfig(target_frame=frame).target_frame
        suffix = source.suffix.lower()
        if suffix == ".json":
            msg = parse_objects(read_text(source, what="objects message", max_bytes=MAX_OBJECTS_BYTES))
            if frame is not None and msg.frame_id is not None and msg.frame_id != frame:
                raise InputError(f"{source}: its frame_id is {msg.frame_id!r}, --frame says {frame!r}")
            text = objects_json(msg.candidates, frame or msg.frame_id)
        elif suffix == ".csv":
            text = objects_json(read_targets_csv(source), frame)
        elif suffix in (".npz", ".ply", ".pcd"):
            text = objects_json(read_object_cloud(source), frame)
        else:
            raise DataFormatError(f"{source}: expected .json, .csv, .npz, .ply or .pcd candidates")
        size = len(text.encode("utf-8"))
        if size > MAX_OBJECTS_BYTES:
            raise InputError(
                f"{source}: {size} bytes as an objects message, more than the node takes "
                f"({MAX_OBJECTS_BYTES}); subsample the cloud"
            )
        parse_objects(text)  # what the node will parse: it must take it
        _send_text(domain, topic, text, wait)

    @ros_app.command("answer")
    def answer_cmd(
        target: Annotated[str, typer.Argument(help="The id of the candidate the person meant.")],
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        topic: Annotated[str, typer.Option(help="Answer topic.")] = "/deixis/answer",
        wait: Annotated[float, typer.Option(help="Seconds to wait for the node to subscribe.")] = 2.0,
    ) -> None:
        """Answer the node's question: the candidate the person meant (it republishes the gesture)."""
        import json

        from deixis.errors import InputError

        if not target.strip():
            raise InputError("the answer must name a candidate id")
        _send_text(domain, topic, json.dumps({"target": target}), wait)

    @ros_app.command("static-tf")
    def static_tf_cmd(
        frame_id: Annotated[str, typer.Option("--frame-id", help="The parent frame (base_link).")],
        child_frame_id: Annotated[
            str, typer.Option("--child-frame-id", help="The child frame (camera_link).")
        ],
        x: Annotated[float, typer.Option(help="Translation x (m).")] = 0.0,
        y: Annotated[float, typer.Option(help="Translation y (m).")] = 0.0,
        z: Annotated[float, typer.Option(help="Translation z (m).")] = 0.0,
        roll: Annotated[float, typer.Option(help="Rotation about x (rad), then pitch, then yaw.")] = 0.0,
        pitch: Annotated[float, typer.Option(help="Rotation about y (rad).")] = 0.0,
        yaw: Annotated[float, typer.Option(help="Rotation about z (rad).")] = 0.0,
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        duration: Annotated[
            float | None, typer.Option(help="Stop after this many seconds (default: until Ctrl-C).")
        ] = None,
    ) -> None:
        """Publish a fixed transform on /tf_static while it runs, as tf2_ros static_transform_publisher."""
        import threading

        from scipy.spatial.transform import Rotation

        from deixis.errors import InputError
        from deixis.ros.tools import StaticTFPublisher

        values = (x, y, z, roll, pitch, yaw)
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"the transform must be finite numbers, got {values}")
        q = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()  # ROS's RPY: fixed axes x, y, z
        with StaticTFPublisher(domain) as pub:
            pub.publish(frame_id, child_frame_id, (x, y, z), tuple(float(v) for v in q))
            threading.Event().wait(duration)  # returns at once for 0; Ctrl-C / SIGTERM end it otherwise

    @ros_app.command("nodes")
    def nodes_cmd(
        domain: Annotated[int, typer.Option(help=_DOMAIN_HELP, envvar="ROS_DOMAIN_ID")] = 0,
        wait: Annotated[float, typer.Option(help="Seconds to listen to discovery.")] = 2.0,
        json_out: Annotated[bool, typer.Option("--json", help="Print the nodes as JSON lines.")] = False,
    ) -> None:
        """List the ROS 2 nodes of the domain with their topics, as ros2 node list / info do."""
        import time

        from rich.console import Console
        from rich.markup import escape

        from deixis.cli.common import echo_json
        from deixis.ros.graph import GraphObserver

        out = Console(highlight=False)
        with GraphObserver(domain) as graph:
            deadline = time.monotonic() + max(0.0, wait)
            while (left := deadline - time.monotonic()) > 0:
                graph.update(min(0.1, left))
            nodes = graph.nodes()
        for node in nodes:
            if json_out:
                echo_json(
                    {
                        "node": node.full_name,
                        "publishers": [[e.topic, e.type, e.type_hash] for e in node.publishers],
                        "subscriptions": [[e.topic, e.type, e.type_hash] for e in node.subscriptions],
                    }
                )
                continue
            out.print(escape(node.full_name))
            for title, endpoints in (("Subscribers", node.subscriptions), ("Publishers", node.publishers)):
                out.print(f"  {title}:")
                for e in endpoints:
                    out.print(f"    {escape(e.topic)}: {escape(e.type)}")
