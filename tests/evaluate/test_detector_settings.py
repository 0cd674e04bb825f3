"""Detector perception runs with `mtrack detect`'s inference settings (params detect), not with the
ones its checkpoint was trained with; the settings are part of the run's fingerprint."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
import yaml
from torchvision.ops import box_iou

from stages.agents.params import AgentParams
from stages.detect.checkpoint import load_model, save_checkpoint
from stages.detect.inference import inference_settings
from stages.detect.model import build_model
from stages.detect.params import DetectParams
from stages.detect.predictor import DetectorPredictor
from stages.evaluate import EvaluateParams, RunSpec
from stages.evaluate import runner as R
from stages.params import load_section
from stages.track.params import TrackParams
from tests.detect.conftest import tiny_model

# What the checkpoint was trained with: a cut no untrained detection passes, and a loose NMS.
STORED = {"score_thresh": 0.9, "nms_thresh": 0.95, "refine": False, "mask_rescore": False}


@pytest.fixture(scope="module")
def checkpoint(generated_root, tmp_path_factory) -> Path:
    """An untrained tiny detector over the generated world's classes (its boxes overlap plenty)."""
    from stages.alfred.reader import load_trajectory

    root = R.locate(str(generated_root))
    types: set[str] = set()
    for task in R.split_tasks(root, "valid_unseen"):
        traj = load_trajectory(root.traj_path("valid_unseen", task), "valid_unseen", task)
        types |= R.scene_classes(traj, root.root) | {o.object_type for o in traj.scene.object_poses}
    classes = ["__background__", *sorted(types)]
    cfg = dataclasses.replace(tiny_model(), box_score_thresh=STORED["score_thresh"], box_nms_thresh=STORED["nms_thresh"])
    torch.manual_seed(0)
    model = build_model(cfg, len(classes))
    path = tmp_path_factory.mktemp("detector") / "checkpoint.pt"
    save_checkpoint(path, {"model": model.state_dict(), "config": dataclasses.asdict(cfg), "classes": classes,
                           "step": 0, "params": {**dataclasses.asdict(DetectParams()), **STORED}})
    return path


def spec(root, checkpoint: Path, params: Path, perception: str = "detector") -> RunSpec:
    ev = EvaluateParams(workers=1, detector_checkpoint=str(checkpoint))
    return RunSpec(run="t", split="valid_unseen", agent="perturbed", tracker="gt", perception=perception,
                   alfred=str(root), milestones=None, evaluate=ev, track=TrackParams(), agents=AgentParams(),
                   **R.detector_fields(perception, ev, params))


def write_params(tmp_path: Path, name: str, **detect) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"detect": detect}))
    return path


def first_view(root):
    from stages.alfred.reader import load_trajectory
    from stages.world import Simulator, load_alfred_scene

    r = R.locate(str(root))
    task, _ = R.episode_list(r, "valid_unseen")[0]
    return Simulator(load_alfred_scene(load_trajectory(r.traj_path("valid_unseen", task), "valid_unseen", task), r.root))


def worst_overlap(dets) -> float:
    worst = 0.0
    for i, a in enumerate(dets):
        for b in dets[i + 1 :]:
            if a.label == b.label:
                worst = max(worst, float(box_iou(torch.tensor([a.box]), torch.tensor([b.box]))))
    return worst


def test_evaluate_perceives_with_the_detect_sections_settings(generated_root, checkpoint, tmp_path):
    strict = write_params(tmp_path, "strict", score_thresh=0.0, nms_thresh=0.2, refine=False, mask_rescore=False)
    loose = write_params(tmp_path, "loose", score_thresh=0.0, nms_thresh=0.9, refine=False, mask_rescore=True)
    sim = first_view(generated_root)
    s_strict, s_loose = spec(generated_root, checkpoint, strict), spec(generated_root, checkpoint, loose)
    a = R.Worker(s_strict).perceive(sim)
    b = R.Worker(s_loose).perceive(sim)
    # The checkpoint's own cut (0.9) would leave nothing of an untrained model; its NMS (0.95) would
    # keep boxes the strict settings' NMS removes.
    assert a and b
    assert worst_overlap(a) <= 0.2 < worst_overlap(b)
    assert max(d.score for d in b) < max(d.score for d in a)  # rescored by the masks' mean probability (< 1)
    assert s_strict.detector.nms_thresh == 0.2 and s_loose.detector.mask_rescore
    assert s_strict.fingerprint() != s_loose.fingerprint()  # a resumed run never mixes the two

    # What `mtrack detect` runs with the same params file: the same detections.
    params = load_section(DetectParams, "detect", strict)
    model, classes, _ = load_model(checkpoint)
    ref = DetectorPredictor.with_settings(model, classes, inference_settings(params)).predict([sim.render().rgb])[0]
    assert [(d.label, d.score, d.box) for d in ref] == [(d.label, d.score, d.box) for d in a]


def test_the_fingerprint_holds_the_detector_and_only_for_detector_perception(generated_root, checkpoint, tmp_path):
    one = write_params(tmp_path, "one", score_thresh=0.3)
    two = write_params(tmp_path, "two", score_thresh=0.5)
    assert spec(generated_root, checkpoint, one).fingerprint() != spec(generated_root, checkpoint, two).fingerprint()
    # Another detector file under the same path is another run; the oracle reads no detector at all.
    s = spec(generated_root, checkpoint, one)
    assert s.detector_digest and dataclasses.replace(s, detector_digest="0" * 16).fingerprint() != s.fingerprint()
    o1, o2 = (spec(generated_root, checkpoint, p, "oracle") for p in (one, two))
    assert o1.detector is None and o1.fingerprint() == o2.fingerprint()
    moved = dataclasses.replace(o1, evaluate=dataclasses.replace(o1.evaluate, detector_checkpoint="elsewhere.pt"))
    assert moved.fingerprint() == o1.fingerprint()


def test_a_detector_run_without_settings_is_a_bug_not_a_default(generated_root, checkpoint, tmp_path):
    s = dataclasses.replace(spec(generated_root, checkpoint, write_params(tmp_path, "p")), detector=None)
    with pytest.raises(ValueError, match="RunSpec.detector"):
        R.make_perception(s)
