"""Benchmarks of target resolution (paper Sec. 5): a large point-cloud scene in one frame."""

from __future__ import annotations

import numpy as np

from deixis.bench import BenchContext, BenchResult, time_call

__all__ = ["BENCHMARKS"]


def _scene(n_points: int, n_objects: int, seed: int):  # type: ignore[no-untyped-def]
    from deixis.model.angular import AngularErrorModel
    from deixis.resolve.candidates import Candidates
    from deixis.sim.people import SyntheticPerson

    rng = np.random.default_rng(seed)
    person = SyntheticPerson(position=(2.0, 0.0, 0.0), facing=(-1.0, 0.0, 0.0))
    pose = person.point_at([1.0, 0.0, 0.8])
    centres = np.column_stack(
        [rng.uniform(0.6, 1.4, n_objects), rng.uniform(-0.8, 0.8, n_objects), np.full(n_objects, 0.8)]
    )
    per = n_points // n_objects
    objects = [(f"obj{i}", c + rng.normal(0.0, 0.03, (per, 3))) for i, c in enumerate(centres)]
    return AngularErrorModel.from_preset("NI-Elbow-Hand/T2"), pose, Candidates.from_objects(objects)


def resolve_cloud_300k(ctx: BenchContext) -> BenchResult:
    """Resolve 20 objects of 300k points in total: deixis' path vs the plain numpy reference."""
    from deixis.geometry.frames import hand_frames
    from deixis.model.kernel import angular_distances_numpy
    from deixis.resolve.decide import decide, resolve

    n = 30_000 if ctx.quick else 300_000
    model, pose, cands = _scene(n, 20, ctx.seed)

    def product() -> object:
        return resolve(model, pose, cands, arm="right")

    def reference() -> object:
        ray = pose.ray("elbow-hand", "right")
        rot = hand_frames(ray.direction, pose.up)
        d = angular_distances_numpy(cands.points, ray.origin, rot, model.mean_, model.covariance_)
        return decide(np.minimum.reduceat(d, cands.offsets[:-1]))

    t = time_call(product, ctx.repeat)
    t_ref = time_call(reference, ctx.repeat)
    return BenchResult(
        name="resolve.cloud_300k",
        description=f"resolve {cands.points.shape[0]:,} points in 20 objects (one 30 Hz frame = 33 ms)",
        seconds=t,
        reference_seconds=t_ref,
        reference="plain numpy (transform, atan2, Mahalanobis, reduceat)",
        extra={"points": float(cands.points.shape[0]), "frame_budget_share": t / (1 / 30)},
    )


def resolve_points_27(ctx: BenchContext) -> BenchResult:
    """Resolve 27 point targets (an ATHCC-sized grid): the per-gesture cost of the resolver."""
    from deixis.resolve.decide import resolve

    model, pose, _ = _scene(20, 1, ctx.seed)
    from deixis.resolve.candidates import Candidates

    g = np.stack(np.meshgrid([0.5, 1.0, 1.5], [-0.5, 0.0, 0.5], [0.3, 0.8, 1.3], indexing="ij"), -1).reshape(
        -1, 3
    )
    cands = Candidates.from_points([f"T{i}" for i in range(27)], g)
    t = time_call(lambda: resolve(model, pose, cands, arm="right"), ctx.repeat * 10)
    return BenchResult("resolve.points_27", "resolve one gesture against 27 point targets", t)


BENCHMARKS = {"resolve.cloud_300k": resolve_cloud_300k, "resolve.points_27": resolve_points_27}
