"""The milestone builder (paper section 3.1.1): BERT-CRF tagging of step sentences into milestones.

Python users: ``MilestoneBuilder.load(model_dir).tag(sentences) -> list[list[Milestone]]``.
Stage entry points: :func:`run_train`, :func:`run_milestones` (alias :func:`run`), :func:`run_score`.
"""

from stages.tag.builder import Milestone, MilestoneBuilder
from stages.tag.labels import LABELS, TYPES
from stages.tag.lexicon import words
from stages.tag.params import TagParams
from stages.tag.stage import MILESTONES, merge_steps, run, run_milestones, run_score
from stages.tag.train import run_train

__all__ = ["LABELS", "MILESTONES", "TYPES", "Milestone", "MilestoneBuilder", "TagParams", "merge_steps", "run",
           "run_milestones", "run_score", "run_train", "words"]
