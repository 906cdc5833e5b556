"""The object separation experiment (paper Sec. 8, Figure 7), end to end on rendered frames.

Setup (the paper's Sec. 8.1, in simulation): a table between the robot and the person, two coke cans
(radius 3.3 cm, height 12.2 cm) on it side by side, their *separation* being the gap between the
cans' surfaces (so their centres are ``2 r + separation`` apart): 2-15 cm in 1 cm steps, then 20, 25
and 30 cm. For each separation the robot's Kinect frame is rendered (:mod:`deixis.sim.render`, with
Kinect-like noise) and the cans are found by the perception front end
(:class:`deixis.perception.segment.SceneSegmenter`), *not* taken from the renderer; the renderer's
ground truth is only used to tell which perceived object is which can. A synthetic person
(:mod:`deixis.sim.people`) standing behind the table then points ``gestures`` times at each can; each
gesture's angular errors are drawn from the paper's Target-2 statistics (``NI-Elbow-Hand/T2`` and
``NI-Head-Hand/T2``; Target 2 lies between the robot and the person, as the cans do), and both rays of
one gesture carry their own drawn error. Every gesture is resolved (:func:`deixis.resolve.resolve`)
with each ray's model, with and without the mean correction, and the Mahalanobis distance ``D`` of the
intended and of the other can is recorded.

World frame z up (:mod:`deixis.geometry`): the robot's camera 1.4 m up at the origin looking at the
table centre 0.9 m ahead (x), the person 1.75 m tall at x = 1.7 m facing the robot. The poses are
moved into the camera frame (``pose.transformed``), where the perceived objects live.

Ambiguity ends, per ray and correction, at the smallest tested separation from which on no gesture
leaves the other can within ``d_thresh`` (the paper's reading: "D of the unintended object is always
over the threshold"); ``None`` if that does not happen within the tested range. The fraction of
gestures the resolver's decision rule calls ambiguous is reported too.

Everything here is simulation: the person's errors follow the model by construction, unlike the
paper's one real user who was not in the training set.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from deixis.errors import InputError

__all__ = [
    "PRESETS",
    "SEPARATIONS",
    "SEPARATION_FILES",
    "SeparationConfig",
    "SeparationResult",
    "SeparationRow",
    "run_separation",
    "write_separation",
]

#: The paper's separations (metres): 2-15 cm by 1 cm, then 20, 25, 30 cm.
SEPARATIONS: tuple[float, ...] = tuple(round(c / 100, 2) for c in [*range(2, 16), 20, 25, 30])
#: The files :func:`write_separation` writes, by kind.
SEPARATION_FILES: dict[str, str] = {
    "figure": "figure7.png",
    "csv": "separation.csv",
    "markdown": "separation.md",
    "json": "separation.json",
}
#: The error model of each ray: the paper's Target-2 rows for OpenNI (the tracker of its Sec. 8).
PRESETS: dict[str, str] = {"elbow-hand": "NI-Elbow-Hand/T2", "head-hand": "NI-Head-Hand/T2"}


@dataclass(frozen=True)
class SeparationConfig:
    """Settings of :func:`run_separation`; metres, seconds, the module docstring's geometry."""

    separations: tuple[float, ...] = SEPARATIONS
    gestures: int = 5
    metric: Literal["mahalanobis", "paper"] = "mahalanobis"
    d_thresh: float = 2.0
    rule: Literal["ratio", "threshold", "probability"] = "ratio"
    person_position: tuple[float, float, float] = (1.7, 0.0, 0.0)
    person_height: float = 1.75
    arm: Literal["right", "left"] = "right"
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.separations or any(not (np.isfinite(s) and s >= 0) for s in self.separations):
            raise InputError(f"separations must be non-negative metres, got {self.separations!r}")
        if self.gestures < 1:
            raise InputError(f"need at least one gesture per can, got {self.gestures}")
        if self.metric not in ("mahalanobis", "paper"):
            raise InputError(f"unknown metric {self.metric!r}; expected mahalanobis or paper")
        if not (np.isfinite(self.d_thresh) and self.d_thresh > 0):
            raise InputError(f"d_thresh must be positive, got {self.d_thresh}")


@dataclass(frozen=True)
class SeparationRow:
    """One gesture resolved with one ray's model, corrected or not. Distances are unitless ``D``."""

    separation: float
    target: str
    gesture: int
    ray: str
    corrected: bool
    d_intended: float
    d_other: float
    decision: str
    resolved_to: str | None
    question: str | None = None


@dataclass(frozen=True)
class FramePerception:
    """How perception did on one separation's frame.

    Objects found, whether both cans were matched, and each can's centroid offset: the horizontal distance
    (metres) of the perceived centroid (of the visible surface) from the can's axis.
    """

    separation: float
    n_objects: int
    matched: bool
    centroid_offsets: tuple[float, ...] = ()


@dataclass(frozen=True)
class SeparationResult:
    """The experiment's rows, the perception record, and summaries (see the module docstring)."""

    rows: tuple[SeparationRow, ...]
    frames: tuple[FramePerception, ...]
    config: SeparationConfig
    models: dict[str, str] = field(default_factory=dict)

    @property
    def rays(self) -> tuple[str, ...]:
        """The rays of the rows, each once, in order of first appearance."""
        return tuple(dict.fromkeys(r.ray for r in self.rows))

    def _select(self, ray: str, corrected: bool, separation: float | None = None) -> list[SeparationRow]:
        return [
            r
            for r in self.rows
            if r.ray == ray
            and r.corrected == corrected
            and (separation is None or r.separation == separation)
        ]

    def summary(self) -> list[dict[str, Any]]:
        """One row per separation, ray and correction.

        Mean/min/max ``D`` of the intended and the other can, the share of gestures whose other can is within
        ``d_thresh``, and the share decided ambiguous.
        """
        out = []
        for ray in self.rays:
            for corrected in (True, False):
                for sep in self.config.separations:
                    rows = self._select(ray, corrected, sep)
                    if not rows:
                        continue
                    di = np.array([r.d_intended for r in rows])
                    do = np.array([r.d_other for r in rows])
                    out.append(
                        {
                            "separation_cm": round(sep * 100, 1),
                            "ray": ray,
                            "corrected": corrected,
                            "n": len(rows),
                            "d_intended_mean": float(np.mean(di)),
                            "d_intended_max": float(np.max(di)),
                            "d_other_mean": float(np.mean(do)),
                            "d_other_min": float(np.min(do)),
                            "other_within_thresh": float(np.mean(do <= self.config.d_thresh)),
                            "ambiguous": float(np.mean([r.decision == "ambiguous" for r in rows])),
                            "intended_lower": float(np.mean(di < do)),
                        }
                    )
        return out

    def ambiguity_ends(self, ray: str, corrected: bool = True) -> float | None:
        """The smallest tested separation from which on no gesture has the other can within ``d_thresh``.

        ``d_thresh`` is in metres; None if ambiguity does not end within the tested separations.
        """
        seps = sorted(self.config.separations)
        end: float | None = None
        for sep in reversed(seps):
            rows = self._select(ray, corrected, sep)
            if not rows or any(r.d_other <= self.config.d_thresh for r in rows):
                break
            end = sep
        return end

    def decision_ambiguity_ends(self, ray: str, corrected: bool = True) -> float | None:
        """Like :meth:`ambiguity_ends`, by the resolver's decision (no gesture decided ambiguous)."""
        end: float | None = None
        for sep in sorted(self.config.separations, reverse=True):
            rows = self._select(ray, corrected, sep)
            if not rows or any(r.decision == "ambiguous" for r in rows):
                break
            end = sep
        return end

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly summary (no per-gesture rows)."""
        ends = {
            f"{ray}/{'corrected' if c else 'uncorrected'}": {
                "threshold_cm": None if (e := self.ambiguity_ends(ray, c)) is None else round(e * 100, 1),
                "decision_cm": None
                if (d := self.decision_ambiguity_ends(ray, c)) is None
                else round(d * 100, 1),
            }
            for ray in self.rays
            for c in (True, False)
        }
        return {
            "config": {**asdict(self.config), "separations": list(self.config.separations)},
            "models": self.models,
            "ambiguity_ends": ends,
            "perception": [asdict(f) for f in self.frames],
            "summary": self.summary(),
            "simulation": True,
        }

    # -- outputs -----------------------------------------------------------------------------------
    def csv_text(self) -> str:
        """Every row as CSV (``separation_cm`` and distances)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(
            [
                "separation_cm",
                "target",
                "gesture",
                "ray",
                "corrected",
                "d_intended",
                "d_other",
                "decision",
                "resolved_to",
            ]
        )
        for r in self.rows:
            w.writerow([
                f"{r.separation * 100:.1f}", r.target, r.gesture, r.ray, int(r.corrected),
                f"{r.d_intended:.4f}", f"{r.d_other:.4f}", r.decision, r.resolved_to or "",
            ])  # fmt: skip
        return buf.getvalue()

    def markdown(self) -> str:
        """The summary table and the separations where ambiguity ends, as Markdown."""
        c = self.config
        lines = [
            "# Object separation experiment (simulation; paper Sec. 8, Figure 7)",
            "",
            f"Models: {', '.join(f'{k}: {v}' for k, v in self.models.items())}; metric {c.metric}; "
            f"D_thresh = {c.d_thresh}; {c.gestures} gestures per can per separation; seed {c.seed}. "
            "Separation = gap between the cans' surfaces.",
            "",
            "| ray | correction | ambiguity ends (no other can within D_thresh) | no ambiguous decision |",
            "|---|---|---|---|",
        ]
        top = f"not within {max(c.separations) * 100:g} cm"

        def cm(value: float | None) -> str:
            return top if value is None else f"from {value * 100:g} cm"

        for ray in self.rays:
            for corr in (True, False):
                e = cm(self.ambiguity_ends(ray, corr))
                d = cm(self.decision_ambiguity_ends(ray, corr))
                lines.append(f"| {ray} | {'corrected' if corr else 'uncorrected'} | {e} | {d} |")
        lines += [
            "",
            "| separation (cm) | ray | corrected | D intended mean (max) | D other mean (min) "
            "| other <= D_thresh | ambiguous |",
            "|---|---|---|---|---|---|---|",
        ]
        for s in self.summary():
            lines.append(
                f"| {s['separation_cm']:g} | {s['ray']} | {'yes' if s['corrected'] else 'no'} | "
                f"{s['d_intended_mean']:.2f} ({s['d_intended_max']:.2f}) | {s['d_other_mean']:.2f} "
                f"({s['d_other_min']:.2f}) | {s['other_within_thresh']:.0%} | {s['ambiguous']:.0%} |"
            )
        bad = [f for f in self.frames if not f.matched]
        found = len(self.frames) - len(bad)
        note = f" (not at {', '.join(f'{f.separation * 100:g} cm' for f in bad)})" if bad else ""
        lines += [
            "",
            f"Perception: both cans found as separate objects in {found} of {len(self.frames)} frames{note}.",
        ]
        offsets = [o for f in self.frames for o in f.centroid_offsets]
        if offsets:
            lines.append(
                f"Perceived can centroids (of the visible surface) lie {np.mean(offsets) * 1000:.1f} mm "
                "(mean) from the can axis horizontally, towards the camera (a visible-surface centroid)."
            )
        return "\n".join(lines) + "\n"

    def figure(self, path: str | os.PathLike[str]) -> None:
        """Figure 7: D of the intended (green) and the other (red) can against the separation.

        One panel per ray; solid corrected, dashed uncorrected; mean over gestures with min-max bands.
        """
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        rays = self.rays or tuple(self.models)  # no rows: perception missed a can at every separation
        fig, axes = plt.subplots(1, len(rays), figsize=(5.2 * len(rays), 4.0), squeeze=False, sharey=True)
        summ = self.summary()
        for ax, ray, letter in zip(axes[0], rays, "abcdefgh", strict=False):
            for corrected, style in ((True, "-"), (False, "--")):
                rows = [s for s in summ if s["ray"] == ray and s["corrected"] == corrected]
                x = [s["separation_cm"] for s in rows]
                for key, colour, name in (
                    ("intended", "tab:green", "intended"),
                    ("other", "tab:red", "other"),
                ):
                    per = [self._select(ray, corrected, s["separation_cm"] / 100) for s in rows]
                    vals = [[getattr(r, f"d_{key}") for r in p] for p in per]
                    mean = [float(np.mean(v)) for v in vals]
                    label = f"{name}, {'corrected' if corrected else 'uncorrected'}"
                    ax.plot(x, mean, style, color=colour, label=label, marker="o", ms=3)
                    ax.fill_between(
                        x, [min(v) for v in vals], [max(v) for v in vals], color=colour,
                        alpha=0.12 if corrected else 0.06, linewidth=0,
                    )  # fmt: skip
            ax.axhline(self.config.d_thresh, color="0.4", lw=0.8, ls=":")
            ax.set_title(f"({letter}) {ray}: {self.models.get(ray, '')}")
            ax.set_xlabel("separation between the cans (cm)")
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel(f"Mahalanobis distance D ({self.config.metric})")
        axes[0][-1].legend(fontsize=7, loc="upper left")
        fig.suptitle(
            "Object separation test (simulation: rendered Kinect frames, synthetic person)", fontsize=10
        )
        fig.tight_layout()
        from deixis.outputs import write_bytes

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        plt.close(fig)
        write_bytes(path, buf.getvalue())


def _match(scene: Any, truth_in_camera: NDArray[np.float64], max_dist: float = 0.06) -> list[int] | None:
    """Index of the perceived object nearest to each true can (horizontally), or None if ambiguous."""
    if len(scene) < len(truth_in_camera):
        return None
    cents = scene.centroids
    idx = []
    for t in truth_in_camera:
        d = np.linalg.norm((cents - t)[:, [0, 2]], axis=1)
        i = int(np.argmin(d))
        if d[i] > max_dist or i in idx:
            return None
        idx.append(i)
    return idx


def _label_of(target: str | None, ids: list[str], labels: list[str]) -> str | None:
    if target is None:
        return None
    return labels[ids.index(target)] if target in ids else target


def run_separation(
    config: SeparationConfig = SeparationConfig(),
    *,
    progress: Callable[[int, int], None] | None = None,
) -> SeparationResult:
    """Run the experiment of the module docstring; ``progress(done, total)`` is called per separation."""
    from deixis.model.angular import AngularErrorModel
    from deixis.perception.segment import SceneSegmenter
    from deixis.resolve.candidates import Candidates
    from deixis.resolve.decide import ResolverConfig, resolve
    from deixis.sim.people import SyntheticPerson, sample_errors
    from deixis.sim.render import render, robot_camera, tabletop_scene

    models = {ray: AngularErrorModel.from_preset(name, metric=config.metric) for ray, name in PRESETS.items()}
    rng = np.random.default_rng(config.seed)
    camera2world = robot_camera()
    person = SyntheticPerson(
        position=config.person_position, facing=(-1.0, 0.0, 0.0), height=config.person_height
    )
    segmenter: SceneSegmenter | None = None
    rows: list[SeparationRow] = []
    frames: list[FramePerception] = []
    total = len(config.separations)
    for step, sep in enumerate(config.separations):
        scene_spec = tabletop_scene(sep)
        frame = render(scene_spec, camera2world, supersample=1, rng=rng)
        if segmenter is None:
            segmenter = SceneSegmenter(frame.intrinsics, rng=config.seed)
        scene = segmenter.segment(frame.depth)
        cans = frame.objects
        w2c = frame.world2camera
        centres_cam = frame.to_camera([c.center for c in cans])
        idx = _match(scene, centres_cam)
        if idx is None:
            frames.append(FramePerception(sep, len(scene), False))
            if progress is not None:
                progress(step + 1, total)
            continue
        c2w = frame.camera2world
        offsets = []
        for i, can in zip(idx, cans, strict=True):
            in_world = c2w[:3, :3] @ scene.objects[i].centroid + c2w[:3, 3]
            offsets.append(float(np.linalg.norm(in_world[:2] - can.center[:2])))
        frames.append(FramePerception(sep, len(scene), True, tuple(offsets)))
        ids = [scene.objects[i].id for i in idx]
        # Name the perceived cans as a person would ("can", not "can A"), so questions read naturally.
        names = {oid: cans[k].label.split()[0] for k, oid in enumerate(ids)}
        candidates = Candidates.from_objects(
            [(o.id, o.points.astype(np.float64)) for o in scene.objects],
            labels=[names.get(o.id, o.label) for o in scene.objects],
        )
        for t, can in enumerate(cans):
            target = can.center
            for g in range(config.gestures):
                errors = sample_errors(models, rng)
                pose = person.point_at(target, errors=errors, arm=config.arm)
                pose_cam = pose.transformed(w2c[:3, :3], w2c[:3, 3])
                for ray, model in models.items():
                    for corrected in (True, False):
                        res = resolve(
                            model,
                            pose_cam,
                            candidates,
                            arm=config.arm,
                            config=ResolverConfig(
                                d_thresh=config.d_thresh, rule=config.rule, correction=corrected
                            ),
                            ask=corrected,
                        )
                        dist = {c.id: c.distance for c in res.candidates}
                        rows.append(
                            SeparationRow(
                                separation=sep,
                                target=can.label,
                                gesture=g,
                                ray=ray,
                                corrected=corrected,
                                d_intended=float(dist[ids[t]]),
                                d_other=float(dist[ids[1 - t]]),
                                decision=res.decision,
                                resolved_to=_label_of(res.target, ids, [c.label for c in cans]),
                                question=res.question,
                            )
                        )
        if progress is not None:
            progress(step + 1, total)
    return SeparationResult(tuple(rows), tuple(frames), config, dict(PRESETS))


def write_separation(result: SeparationResult, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write the separation experiment's figure and tables into ``out_dir``; returns the paths by kind.

    The files: ``figure7.png``, ``separation.csv`` (every gesture), ``separation.md`` (summary) and
    ``separation.json``.

    The folder appears whole, once the four files are written (:func:`deixis.outputs.staged_directory`);
    an existing ``out_dir`` is replaced only if deixis wrote it or it holds nothing but these files.
    """
    from deixis.outputs import staged_directory, write_json, write_text

    out = Path(out_dir)
    with staged_directory(out, names=SEPARATION_FILES.values()) as staging:
        result.figure(staging / SEPARATION_FILES["figure"])
        write_text(staging / SEPARATION_FILES["csv"], result.csv_text())
        write_text(staging / SEPARATION_FILES["markdown"], result.markdown())
        write_json(staging / SEPARATION_FILES["json"], result.to_dict())
    return {kind: out / name for kind, name in SEPARATION_FILES.items()}
