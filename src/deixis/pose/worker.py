"""MediaPipe Pose in a worker process, fed through a ring of shared memory.

Why a process
    In one process MediaPipe's detection competes with everything else for the interpreter: its
    Tasks API hands every C call to a dispatcher thread and back (two thread switches a frame, each
    needing the GIL), and the landmarks and the mask are converted in Python. With PNG decoding and
    depth segmentation running beside it in threads, each hand-over can wait for the thread holding
    the GIL (up to the 5 ms switch interval); on the 2-core machine the threaded loop was measured as
    slow as the sequential one (``deixis bench rgbd.loop``, docs/RGBD.md). In its own process
    MediaPipe has an interpreter to itself; the parent only copies the colour image in and the mask
    out (about 0.2 ms each at VGA).

The ring
    Two shared-memory blocks of ``slots`` slots each: colour images in (``(h, w, 3)`` uint8), masks
    out (``num_poses`` times ``(h, w)`` float32). :meth:`PoseWorker.submit` copies a frame into a free
    slot and sends its number and timestamp down a pipe; the worker detects, writes the masks into the
    same slot and sends the landmarks back; :meth:`PoseWorker.result` takes the results in submission
    order. With two slots the next frame is queued while the worker runs the current one, so the
    worker never waits for the parent between frames. The results are MediaPipe's own, bit for bit:
    the worker calls :meth:`deixis.pose.mediapipe.MediaPipePose.detect` on the same pixels and
    timestamps, in the same order.

Cleaning up
    :meth:`PoseWorker.close` (also the end of a ``with`` block, on an error or a signal) stops the
    worker, ends it if it does not stop within a few seconds, and unlinks both blocks; it runs at
    interpreter exit too if nobody called it. The worker is ``python -m deixis.pose.worker`` in a
    process group of its own, so the terminal's Ctrl-C reaches the parent only, which closes it (as
    on SIGTERM, turned into an exception by :mod:`deixis.cli.app`). It exits by itself when the
    parent's end of the pipe closes, so a parent killed outright leaves no worker behind (and
    multiprocessing's resource tracker unlinks the blocks then). A worker that dies is reported as a
    :class:`~deixis.errors.WorkerError` by the next call that needs it.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import time
import weakref
from collections import deque
from multiprocessing.connection import Connection, wait
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError, InputError, MissingDependencyError, WorkerError

__all__ = ["SHM_PREFIX", "PoseWorker"]

#: The names of the shared-memory blocks start with this (``/dev/shm/deixis_pose_*`` on Linux).
SHM_PREFIX = "deixis_pose_"

#: The errors a worker reports by name and the parent raises again as such.
_ERRORS: dict[str, type[Exception]] = {
    "DataFormatError": DataFormatError,
    "InputError": InputError,
    "MissingDependencyError": MissingDependencyError,
}


def _serve(
    conn: Connection,
    model_path: str,
    options: dict[str, Any],
    names: tuple[str, str | None],
    shape: tuple[int, int],
    slots: int,
) -> None:
    """The worker's loop: load the model, then detect on each slot the parent names, until told to stop."""
    from multiprocessing import resource_tracker, shared_memory

    from deixis.errors import DeixisError
    from deixis.pose.mediapipe import MediaPipePose

    h, w = shape
    blocks = []
    pose = None
    colors: NDArray[np.uint8] | None = None
    masks: NDArray[np.float32] | None = None
    try:
        for name in names:
            if name is not None:
                blocks.append(shared_memory.SharedMemory(name))
                # Python 3.11 registers an attached block with this process's resource tracker, which
                # would unlink it when the worker exits: the parent owns the blocks.
                resource_tracker.unregister(blocks[-1]._name, "shared_memory")  # type: ignore[attr-defined]
        colors = np.ndarray((slots, h, w, 3), dtype=np.uint8, buffer=blocks[0].buf)
        if names[1] is not None:
            masks = np.ndarray((slots, options["num_poses"], h, w), dtype=np.float32, buffer=blocks[1].buf)
        try:
            pose = MediaPipePose(model_path, **options)
        except DeixisError as err:
            conn.send(("error", type(err).__name__, str(err)))
            return
        conn.send(("ready",))
        while True:
            try:
                message = conn.recv()
            except EOFError:  # the parent is gone
                return
            if message[0] == "stop":
                return
            _, slot, timestamp_ms = message
            t0 = time.perf_counter()
            try:
                people = pose.detect(colors[slot], timestamp_ms=timestamp_ms)
            except DeixisError as err:
                conn.send(("error", type(err).__name__, str(err)))
                continue
            out = []
            for k, person in enumerate(people):
                has_mask = masks is not None and person.mask is not None and k < masks.shape[1]
                if has_mask:
                    assert masks is not None and person.mask is not None
                    masks[slot, k] = person.mask
                out.append((person.pixels, person.confidence, has_mask))
            conn.send(("done", slot, out, time.perf_counter() - t0))
    except (EOFError, BrokenPipeError, ConnectionResetError):
        return  # the parent went away while we answered
    finally:
        if pose is not None:
            pose.close()
        colors = masks = None  # views into the blocks: a block with views left cannot close
        for block in blocks:
            block.close()
        conn.close()


def main(argv: list[str] | None = None) -> None:
    """The worker process's entry point: ``python -m deixis.pose.worker FD SETTINGS_JSON``."""
    import json
    import sys

    args = sys.argv[1:] if argv is None else argv
    settings = json.loads(args[1])
    conn = Connection(int(args[0]))
    _serve(
        conn, settings["model"], settings["options"], (settings["colors"], settings["masks"]),
        (settings["height"], settings["width"]), settings["slots"],
    )  # fmt: skip


def _cleanup(process: Any, conn: Connection, blocks: list[Any]) -> None:
    """Stop ``process`` (asked, then terminated, then killed) and unlink ``blocks``; safe to repeat."""
    import subprocess

    if process is not None and process.poll() is None:
        with contextlib.suppress(OSError, ValueError):
            conn.send(("stop",))
        for stop in (None, process.terminate, process.kill):
            if stop is not None:
                stop()
            try:
                process.wait(timeout=5.0)
                break
            except subprocess.TimeoutExpired:
                continue
    with contextlib.suppress(OSError):
        conn.close()
    while blocks:
        block = blocks.pop()
        block.close()
        with contextlib.suppress(FileNotFoundError):
            block.unlink()


class PoseWorker:
    """:class:`~deixis.pose.mediapipe.MediaPipePose` in a worker process (module docstring).

    Parameters
    ----------
    model_path : path
        The ``.task`` bundle.
    shape : tuple of int
        ``(height, width)`` of every colour image it will be given.
    num_poses, video, min_confidence, masks
        As for :class:`~deixis.pose.mediapipe.MediaPipePose`.
    slots : int
        Frames that can be in flight at once (submitted, result not yet taken).
    start_timeout : float
        Seconds to wait for the worker to load the model.

    Use as a context manager, or call :meth:`close`. Not thread-safe: one thread submits and takes
    results.
    """

    def __init__(
        self,
        model_path: str | os.PathLike[str],
        *,
        shape: tuple[int, int],
        num_poses: int = 1,
        video: bool = True,
        min_confidence: float = 0.5,
        masks: bool = True,
        slots: int = 2,
        start_timeout: float = 120.0,
    ) -> None:
        import importlib.util
        import json
        import multiprocessing
        import subprocess
        import sys
        from multiprocessing import shared_memory

        from deixis.pose.mediapipe import missing_model_message

        path = Path(model_path)
        if not path.is_file():
            raise DataFormatError(f"{path}: no such pose model file ({missing_model_message()})")
        if importlib.util.find_spec("mediapipe") is None:
            raise MissingDependencyError(
                "MediaPipe is needed for pose estimation: pip install 'deixis[pose]'"
            )
        h, w = (int(s) for s in shape)
        if h <= 0 or w <= 0 or slots < 1 or num_poses < 1:
            raise InputError(
                f"expected a positive image shape, slots and num_poses, got {shape}, {slots}, {num_poses}"
            )
        self.shape = (h, w)
        self.slots = slots
        self._blocks: list[Any] = []
        self._process: Any = None
        self._free = deque(range(slots))
        self._pending: deque[int] = deque()
        self._ready = False
        self._start_timeout = start_timeout
        self._closed = False
        self._conn, child = multiprocessing.Pipe()
        self._finalizer = weakref.finalize(self, _cleanup, None, self._conn, self._blocks)
        try:
            tag = f"{SHM_PREFIX}{os.getpid()}_{secrets.token_hex(4)}"
            colors = shared_memory.SharedMemory(f"{tag}_in", create=True, size=slots * h * w * 3)
            self._blocks.append(colors)
            self._colors: NDArray[np.uint8] | None = np.ndarray(
                (slots, h, w, 3), dtype=np.uint8, buffer=colors.buf
            )
            self._masks: NDArray[np.float32] | None = None
            mask_name = None
            if masks:
                size = slots * num_poses * h * w * 4
                block = shared_memory.SharedMemory(f"{tag}_out", create=True, size=size)
                self._blocks.append(block)
                self._masks = np.ndarray((slots, num_poses, h, w), dtype=np.float32, buffer=block.buf)
                mask_name = block.name
            settings = {
                "model": str(path), "colors": colors.name, "masks": mask_name, "height": h, "width": w,
                "slots": slots,
                "options": {"num_poses": num_poses, "video": video, "min_confidence": min_confidence,
                            "masks": masks},
            }  # fmt: skip
            # Its own process group: the terminal's Ctrl-C goes to the parent only, which closes the
            # worker. Standard output stays the parent's (a JSON stream must not get the worker's lines).
            # The worker imports the deixis this process runs, wherever that came from.
            here = str(Path(__file__).resolve().parents[2])
            env = {
                **os.environ,
                "PYTHONPATH": os.pathsep.join([here, *filter(None, [os.environ.get("PYTHONPATH")])]),
            }
            self._process = subprocess.Popen(
                [sys.executable, "-m", "deixis.pose.worker", str(child.fileno()), json.dumps(settings)],
                pass_fds=(child.fileno(),),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                env=env,
                process_group=0,
            )
        except BaseException:
            self.close()
            raise
        finally:
            child.close()
        self._finalizer.detach()
        self._finalizer = weakref.finalize(self, _cleanup, self._process, self._conn, self._blocks)

    # -- talking to the worker ---------------------------------------------------------------------
    def _receive(self, timeout: float | None, doing: str) -> Any:
        """The worker's next message; a :class:`WorkerError` if it dies or stays silent."""
        import subprocess

        if self._closed:
            raise WorkerError(f"the pose worker is closed (while {doing})")
        if not wait([self._conn], timeout):
            self.close()
            raise WorkerError(f"the pose worker did not answer within {timeout:g} s (while {doing})")
        try:
            return self._conn.recv()
        except (EOFError, OSError):  # its end of the pipe closed: the worker is gone
            pass
        try:
            code = self._process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            code = None
        self.close()
        how = f"was killed by signal {-code}" if code is not None and code < 0 else f"exited with code {code}"
        raise WorkerError(f"the pose worker process {how} (while {doing})")

    def _raise(self, message: tuple[Any, ...], doing: str) -> None:
        kind, text = message[1], message[2]
        raise _ERRORS.get(kind, WorkerError)(text if kind in _ERRORS else f"{kind} while {doing}: {text}")

    @property
    def pid(self) -> int:
        """The worker process's id."""
        return int(self._process.pid)

    @property
    def shm_names(self) -> tuple[str, ...]:
        """The names of the shared-memory blocks (gone once closed)."""
        return tuple(b.name for b in self._blocks)

    def wait_ready(self) -> None:
        """Wait until the worker has loaded the model; its load errors are raised here."""
        if self._ready:
            return
        message = self._receive(self._start_timeout, "loading the pose model")
        if message[0] == "error":
            self.close()
            self._raise(message, "loading the pose model")
        self._ready = True

    def submit(self, color_rgb: NDArray[np.uint8], timestamp_ms: int) -> None:
        """Queue the detection of an RGB ``uint8`` image of shape ``(height, width, 3)``."""
        if self._closed:
            raise WorkerError("the pose worker is closed (while sending a frame)")
        img = np.asarray(color_rgb)
        if img.dtype != np.uint8 or img.shape != (*self.shape, 3):
            raise InputError(
                f"expected an RGB uint8 image of shape {(*self.shape, 3)}, got {img.dtype} {img.shape}"
            )
        if not self._free:
            raise InputError(f"all {self.slots} pose slots are in flight: take a result first")
        self.wait_ready()
        assert self._colors is not None
        slot = self._free.popleft()
        self._colors[slot] = img
        try:
            self._conn.send(("detect", slot, int(timestamp_ms)))
        except OSError:
            self._free.appendleft(slot)
            self._receive(0.0, "sending a frame")  # the worker is gone: raises WorkerError
            raise
        self._pending.append(slot)

    @property
    def in_flight(self) -> int:
        """How many submitted frames have no result taken yet."""
        return len(self._pending)

    def result(self, timeout: float | None = None) -> tuple[list[Any], float]:
        """The landmarks of the oldest frame in flight, and the seconds its detection took in the worker.

        The landmarks are :class:`~deixis.pose.mediapipe.Landmarks2D`, as
        :meth:`~deixis.pose.mediapipe.MediaPipePose.detect` returns them (masks copied out of the ring).
        """
        from deixis.pose.mediapipe import Landmarks2D

        if self._closed:
            raise WorkerError("the pose worker is closed (while estimating a pose)")
        if not self._pending:
            raise InputError("no frame in flight: submit one first")
        message = self._receive(timeout, "estimating a pose")
        slot = self._pending.popleft()
        self._free.append(slot)
        if message[0] == "error":
            self._raise(message, "estimating a pose")
        _, done, people, seconds = message
        if done != slot:
            self.close()
            raise WorkerError(f"the pose worker answered slot {done}, expected {slot}")
        out = []
        for k, (pixels, confidence, has_mask) in enumerate(people):
            mask = self._masks[slot, k].copy() if has_mask and self._masks is not None else None
            out.append(Landmarks2D(pixels, confidence, mask=mask))
        return out, float(seconds)

    def close(self) -> None:
        """Stop the worker and unlink the shared memory (module docstring); safe to call again."""
        self._closed = True
        self._colors = self._masks = None  # views into the blocks: a block with views left cannot close
        self._finalizer()

    def __enter__(self) -> PoseWorker:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


if __name__ == "__main__":
    main()
