"""train (resumable, deterministic), detect (Parquet) and score (JSON) on synthetic shards."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torchvision.ops import box_iou

from stages.artifacts import read_json, read_table
from stages.detect import stage
from stages.detect.checkpoint import load_model, read_checkpoint
from stages.detect.detection import decode_mask
from stages.detect.params import TrainParams
from stages.detect.shards import ShardFrames, write_shard
from stages.detect.synthetic import SyntheticFrames
from stages.errors import ArtifactError, MtrackError
from tests.detect.conftest import SIZE, tiny_params


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    from tests.detect.conftest import write_split

    root = tmp_path_factory.mktemp("render")
    write_split(root, "train", 12, seed=0)
    write_split(root, "valid_unseen", 4, seed=1)
    out = root / "model"
    stage.train(tiny_params(6), ShardFrames(root / "train"), out, log=lambda m: None)
    return root, out / "checkpoint.pt"


def test_checkpoint_holds_model_optimizer_step_params_and_classes(trained):
    _, ckpt_path = trained
    ckpt = read_checkpoint(ckpt_path)
    assert ckpt["step"] == 6 and ckpt["classes"][0] == "__background__"
    assert set(ckpt["classes"][1:]) <= SyntheticFrames(1).object_types()
    assert "optimizer" in ckpt and ckpt["params"]["train"]["steps"] == 6
    assert len(ckpt["history"]) == 2 and {"loss", "loss_reachable", "cpu_s"} <= set(ckpt["history"][0])


def test_resumed_training_equals_an_uninterrupted_run(tmp_path: Path):
    src = SyntheticFrames(8, seed=0, size=SIZE)
    stage.train(tiny_params(4), src, tmp_path / "a", log=lambda m: None)
    stage.train(tiny_params(2), src, tmp_path / "b", log=lambda m: None)
    logs: list[str] = []
    stage.train(tiny_params(4), src, tmp_path / "b", log=logs.append)
    assert any("resuming" in m and "step 2" in m for m in logs)
    a = read_checkpoint(tmp_path / "a" / "checkpoint.pt")["model"]
    b = read_checkpoint(tmp_path / "b" / "checkpoint.pt")["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def _three_runs(tmp_path: Path, field: str, same, other) -> dict:
    """Tiny models trained with train.<field> = same, same, other: runs a, b, c; each checkpoint records it."""
    src = SyntheticFrames(8, seed=0, size=SIZE)
    models = {}
    for run, value in (("a", same), ("b", same), ("c", other)):
        p = tiny_params(3)
        setattr(p.train, field, value)
        stage.train(p, src, tmp_path / run, log=lambda m: None)
        ckpt = read_checkpoint(tmp_path / run / "checkpoint.pt")
        assert ckpt["params"]["train"][field] == value
        models[run] = ckpt["model"]
    return models


def _equal(a: dict, b: dict) -> bool:
    return all(torch.equal(a[k], b[k]) for k in a)


def test_bfloat16_training_is_seeded_and_differs_from_float32(tmp_path: Path):
    models = _three_runs(tmp_path, "precision", "bfloat16", "float32")
    assert _equal(models["a"], models["b"])
    assert all(v.dtype != torch.bfloat16 for v in models["a"].values())  # weights stay float32
    assert not _equal(models["a"], models["c"])
    with pytest.raises(ValueError, match="precision"):
        TrainParams(precision="float16")


def test_cropped_training_is_seeded_and_differs_from_whole_frames(tmp_path: Path):
    models = _three_runs(tmp_path, "crop", 64, 0)
    assert _equal(models["a"], models["b"])
    assert not _equal(models["a"], models["c"])
    with pytest.raises(ValueError, match="train.crop"):
        TrainParams(crop=-1)


def test_time_limit_stops_and_saves(tmp_path: Path):
    p = tiny_params(50)
    p.train.time_limit_min = 1e-6
    logs: list[str] = []
    stage.train(p, SyntheticFrames(8, seed=0, size=SIZE), tmp_path, log=logs.append)
    assert read_checkpoint(tmp_path / "checkpoint.pt")["step"] == 1
    assert any("time limit" in m for m in logs)


def test_changed_architecture_refuses_to_resume(trained, tmp_path: Path):
    _, ckpt_path = trained
    (tmp_path / "checkpoint.pt").write_bytes(ckpt_path.read_bytes())
    p = tiny_params(8)
    p.model.fpn_channels = 8
    with pytest.raises(MtrackError, match="'config' differs"):
        stage.train(p, SyntheticFrames(4, seed=0, size=SIZE), tmp_path, log=lambda m: None)


def test_detect_writes_rle_masks_and_reachability(trained, tmp_path: Path):
    root, ckpt = trained
    p = tiny_params()
    p.score_thresh = 0.0
    p.model.box_score_thresh = 0.0
    p.features = True
    out = stage.detect(p, ckpt, ShardFrames(root / "valid_unseen"), tmp_path / "det.parquet")
    df = read_table(out, stage.DETECTIONS)
    assert len(df) > 0
    assert set(df["frame"]) <= {f"synthetic/1/{i:06d}" for i in range(4)}
    row = df.iloc[0]
    mask = decode_mask({"size": [row.mask_height, row.mask_width], "counts": row.mask_rle})
    assert mask.shape == (SIZE, SIZE)
    assert ((df["reachable"] >= 0) & (df["reachable"] <= 1)).all()
    assert (df["x1"] >= df["x0"]).all() and len(row.feature) == p.model.representation_size
    _, classes, _ = load_model(ckpt)
    assert all(classes[c] == lab for c, lab in zip(df["class_id"], df["label"], strict=True))


def test_score_writes_ap_and_reachability(trained, tmp_path: Path):
    root, ckpt = trained
    s = stage.score(tiny_params(), ckpt, ShardFrames(root / "valid_unseen"), tmp_path / "score.json")
    doc = read_json(tmp_path / "score.json", "detect.score")
    for k in ("box_ap50", "box_map", "mask_ap50", "mask_map"):
        assert 0.0 <= doc[k] <= 1.0 and doc[k] == s[k]
    assert doc["frames"] == 4 and doc["objects"] > 0 and "accuracy" in doc["reachable"]
    # The reachability head alone, on every ground-truth box.
    assert doc["reachable_on_truth"]["n"] == doc["objects"]


def test_predictor_scores_reachability_of_given_boxes(trained):
    root, ckpt = trained
    from stages.detect.data import instances
    from stages.detect.predictor import DetectorPredictor

    p = DetectorPredictor.from_checkpoint(ckpt)
    frames = ShardFrames(root / "valid_unseen")
    samples = [frames[0], frames[1]]
    inst = [[i for i in instances(s, 1) if i.label in p.classes] for s in samples]
    probs = p.reachability([s.rgb for s in samples], [[i.box for i in t] for t in inst], [[i.label for i in t] for t in inst])
    assert [len(x) for x in probs] == [len(t) for t in inst]
    assert all(((x >= 0) & (x <= 1)).all() for x in probs)
    one = p.reachability([samples[0].rgb], [[inst[0][0].box]], [[inst[0][0].label]])[0]
    assert one[0] == pytest.approx(probs[0][0], abs=1e-5)  # a box's score does not depend on the others


def test_class_mismatch_names_checkpoint_and_data(trained, tmp_path: Path):
    _, ckpt = trained
    s = SyntheticFrames(1, seed=0, size=SIZE)[0]
    s.object_types = ["Spaceship"] * len(s.object_types)
    write_shard(tmp_path / "shard_00000.npz", [s])
    with pytest.raises(MtrackError, match=r"checkpoint\.pt: class list .* does not match .*Spaceship"):
        stage.detect(tiny_params(), ckpt, ShardFrames(tmp_path), tmp_path / "d.parquet", source_name=str(tmp_path))


def test_corrupt_or_foreign_checkpoint(tmp_path: Path):
    bad = tmp_path / "checkpoint.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ArtifactError, match="checkpoint.pt: not a readable detector checkpoint"):
        read_checkpoint(bad)
    torch.save({"format": "mtrack.detect.checkpoint/v1", "model": {}}, bad)
    with pytest.raises(ArtifactError, match="field 'config' is missing"):
        read_checkpoint(bad)
    with pytest.raises(MtrackError, match="no such checkpoint"):
        read_checkpoint(tmp_path / "none.pt")


def test_tiny_recipe_learns(tmp_path: Path):
    """The tiny recipe for tests: 80 steps on 96x96 synthetic frames cut the loss clearly.

    (The reachability loss only starts to fall after about 40 steps, once boxes are found.)
    """
    p = tiny_params(80)
    p.train.log_every = 10
    p.train.lr = 3e-3
    p.train.checkpoint_every = 100
    stage.train(p, SyntheticFrames(60, seed=7, size=SIZE), tmp_path, log=lambda m: None)
    hist = read_checkpoint(tmp_path / "checkpoint.pt")["history"]
    assert hist[-1]["loss"] < 0.75 * hist[0]["loss"]
    first, last = (sum(h["loss_reachable"] for h in part) / 2 for part in (hist[:2], hist[-2:]))
    assert last < 0.9 * first
    assert np.isfinite([h["loss"] for h in hist]).all()


def test_score_ranks_up_to_eval_max_detections_per_frame(trained, tmp_path: Path):
    root, ckpt = trained
    counts = {}
    for k in (1, 100):
        p = tiny_params()
        p.eval_score_thresh = 0.0
        p.eval_max_detections = k
        s = stage.score(p, ckpt, ShardFrames(root / "valid_unseen"), tmp_path / f"score{k}.json")
        counts[k] = s["detections"]
        assert s["max_detections"] == k
    assert counts[1] <= 4 < counts[100]  # 4 frames
    # The checkpoint's own cap (what agents get) is untouched.
    assert load_model(ckpt)[0].roi_heads.detections_per_img == tiny_params().model.box_detections_per_img


def test_the_predictors_cut_replaces_the_models_own(trained):
    from stages.detect.predictor import DetectorPredictor

    # A cut below the model's box_score_thresh (eval_score_thresh for AP) must keep the boxes the
    # model alone would have dropped, and the model's own cut comes back afterwards.
    root, ckpt = trained
    frames = [ShardFrames(root / "valid_unseen")[i].rgb for i in range(4)]
    low = DetectorPredictor.from_checkpoint(ckpt, score_thresh=0.0)
    low.model.roi_heads.score_thresh = 0.9
    scores = [d.score for dets in low.predict(frames) for d in dets]
    assert low.model.roi_heads.score_thresh == 0.9
    assert scores and min(scores) < 0.9
    high = DetectorPredictor.from_checkpoint(ckpt, score_thresh=0.9)
    assert all(d.score >= 0.9 for dets in high.predict(frames) for d in dets)


def test_the_predictors_nms_replaces_the_models_own(trained):
    from stages.detect.predictor import DetectorPredictor

    root, ckpt = trained
    frames = [ShardFrames(root / "valid_unseen")[i].rgb for i in range(4)]

    def worst_overlap(p: DetectorPredictor) -> float:
        worst = 0.0
        for dets in p.predict(frames):
            for i, a in enumerate(dets):
                for b in dets[i + 1 :]:
                    if a.label == b.label:
                        iou = box_iou(torch.tensor([a.box]), torch.tensor([b.box]))
                        worst = max(worst, float(iou))
        return worst

    loose = DetectorPredictor.from_checkpoint(ckpt, score_thresh=0.0, nms_thresh=0.9)
    assert worst_overlap(loose) > 0.2  # the untrained-ish model repeats boxes: the cut below can bite
    strict = DetectorPredictor.from_checkpoint(ckpt, score_thresh=0.0, nms_thresh=0.2)
    strict.model.roi_heads.nms_thresh = 0.9
    assert worst_overlap(strict) <= 0.2
    assert strict.model.roi_heads.nms_thresh == 0.9  # the model's own comes back
    refined = DetectorPredictor.from_checkpoint(ckpt, score_thresh=0.0, refine=True)
    assert refined.predict(frames[:1])[0] and refined.model.roi_heads.refine is False
    assert refined.nms_in_use == tiny_params().model.box_nms_thresh  # no override: the checkpoint's


def test_mask_rescoring_ranks_by_mask_confidence():
    from stages.detect.predictor import to_detections

    probs = torch.zeros((3, 1, 4, 4))
    probs[0, 0, :2, :2] = 0.6  # 4 pixels at 0.6: score 0.9 -> 0.54
    probs[1, 0, 2:, 2] = 1.0  # 2 pixels at 1.0: score 0.8 stays 0.8
    probs[2, 0] = 0.4  # under the mask cut everywhere: an empty mask scores 0
    out = {
        "boxes": torch.tensor([[0.0, 0, 2, 2], [2, 2, 3, 4], [0, 0, 4, 4]]),
        "labels": torch.tensor([1, 1, 2]),
        "scores": torch.tensor([0.9, 0.8, 0.7]),
        "masks": probs,
        "reachable": torch.tensor([0.1, 0.9, 0.5]),
    }
    classes = ["__background__", "Apple", "Mug"]
    plain = to_detections(out, classes, mask_thresh=0.5)
    assert [round(d.score, 4) for d in plain] == [0.9, 0.8, 0.7]
    rescored = to_detections(out, classes, mask_thresh=0.5, mask_rescore=True)
    assert [round(d.score, 4) for d in rescored] == [0.54, 0.8, 0.0]
    assert [int(d.mask.sum()) for d in rescored] == [4, 2, 0]
    # The score cut acts on the class score, before rescoring.
    assert len(to_detections(out, classes, score_thresh=0.75, mask_rescore=True)) == 2
