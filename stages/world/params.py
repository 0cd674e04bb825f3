"""Typed parameters of the world stage (params.yaml section ``world``)."""

from __future__ import annotations

from dataclasses import dataclass

from stages.params import AT_LEAST_1, NON_NEGATIVE, POSITIVE, Range, check_ranges

# Values outside these would build a world that crashes every episode (or a camera that sees nothing).
RANGES = {
    "width": AT_LEAST_1, "height": AT_LEAST_1, "fov": Range(0, 180, open_lo=True, open_hi=True),
    "visibility_distance": POSITIVE, "max_steps": AT_LEAST_1, "max_fails": AT_LEAST_1, "replay_workers": AT_LEAST_1,
    "render_every": AT_LEAST_1, "frames_per_shard": AT_LEAST_1, "max_trajectories": NON_NEGATIVE,
    "show_frames": AT_LEAST_1, "calibrate_min_samples": AT_LEAST_1, "calibrate_huber_px": POSITIVE,
    "calibrate_prior_px": NON_NEGATIVE,
}


@dataclass
class WorldParams:
    """Simulator, replay and frame-rendering settings."""

    width: int = 300  # frame size in pixels (ALFRED: 300x300)
    height: int = 300
    fov: float = 60.0  # horizontal field of view, degrees
    visibility_distance: float = 1.5  # metres (ALFRED's VISIBILITY_DISTANCE)
    max_steps: int = 1000  # ALFRED's evaluation limits
    max_fails: int = 10
    replay_workers: int = 1  # processes for `world replay` (results do not depend on it)
    # False: replay each trajectory in a scene built without its own expert's lines of sight
    # (leave-one-out), to measure the reconstruction on trajectories it has not seen
    replay_own_sight_lines: bool = True
    # world render: frames along expert trajectories for the detector
    render_every: int = 3  # keep every n-th expert step (the first and interaction frames always)
    frames_per_shard: int = 256
    max_trajectories: int = 0  # per split; 0 = all
    seed: int = 0  # which trajectories when max_trajectories subsamples
    show_frames: int = 8  # frames in a `world show` strip
    # world calibrate: the type table's fit to ALFRED's train bboxes (stages/world/calibrate.py)
    calibrate_min_samples: int = 20  # interactions a type needs to be fitted
    calibrate_huber_px: float = 3.0  # edge errors beyond this count linearly (occlusion, odd poses)
    calibrate_prior_px: float = 5.0  # pull towards the hand table, pixels per unit of log-extent

    def __post_init__(self) -> None:
        check_ranges(self, RANGES)
