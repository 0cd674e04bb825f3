"""Typed parameters of the procedural generator (params.yaml section ``generate``)."""

from __future__ import annotations

from dataclasses import dataclass

from stages.params import AT_LEAST_1, NON_NEGATIVE, PROBABILITY, check_ranges


@dataclass
class GenerateParams:
    """How many tasks to generate, from how many floor plans, and how to check them.

    ``n_valid`` is per validation split (valid_seen and valid_unseen each get that many).
    Floor plans are split by room kind: ``train_floor_plans`` per kind serve train and
    valid_seen, ``unseen_floor_plans`` per kind only valid_unseen.
    """

    n_train: int = 200
    n_valid: int = 40
    seed: int = 0
    train_floor_plans: int = 6  # per room kind (kitchen, living room, bedroom, bathroom)
    unseen_floor_plans: int = 2  # per room kind, never used by train / valid_seen
    annotations: int = 3  # annotations per task (ALFRED: 3)
    sliced_fraction: float = 0.15  # of the tasks whose type and room allow a sliced object
    objects_per_task: int = 22  # movable objects placed per task (besides the task's own)
    # "world": replay every task in stages.world's Simulator and keep only those that succeed;
    # "geometry": only the generator's own visibility / distance rules (faster, no renderer).
    validate: str = "world"
    max_attempts: int = 6  # replay rounds: failed tasks are replaced and everything replayed again
    workers: int = 2  # processes for the replay check (results do not depend on it)

    def __post_init__(self) -> None:
        check_ranges(self, RANGES)


RANGES = {
    "n_train": AT_LEAST_1, "n_valid": AT_LEAST_1, "train_floor_plans": AT_LEAST_1, "unseen_floor_plans": AT_LEAST_1,
    "annotations": AT_LEAST_1, "sliced_fraction": PROBABILITY, "objects_per_task": NON_NEGATIVE,
    "max_attempts": AT_LEAST_1, "workers": AT_LEAST_1,
}
