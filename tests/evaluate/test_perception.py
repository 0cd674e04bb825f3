"""Perception in the runner: a frame is detected only when read, a view seen again (scene unchanged)
not again; the detector's classes are checked against what the world shows (on the generated world)."""

from __future__ import annotations

import pytest

from stages.agents.params import AgentParams
from stages.errors import MtrackError
from stages.evaluate import EvaluateParams, RunSpec
from stages.evaluate import runner as R
from stages.track.params import TrackParams


def spec(root, tracker="gt") -> RunSpec:
    return RunSpec(run="t", split="valid_unseen", agent="perturbed", tracker=tracker, perception="oracle",
                   alfred=str(root), milestones=None, evaluate=EvaluateParams(), track=TrackParams(),
                   agents=AgentParams())


def test_lazy_detection_changes_nothing_but_the_work(generated_root, monkeypatch):
    s = spec(generated_root)
    eps = R.select(R.episode_list(R.locate(s.alfred), s.split), sample=3)

    def go():
        w = R.Worker(s)
        out = [w.episode(t, r) for t, r in eps]
        return [e for e, _ in out], [rows for _, rows in out], w.frames_detected

    lazy_eps, lazy_rows, lazy_frames = go()
    real_init = R._LazyDetections.__init__

    def eager(self, worker, sim):
        real_init(self, worker, sim)
        self.resolve()

    monkeypatch.setattr(R._LazyDetections, "__init__", eager)
    monkeypatch.setattr(R, "VIEW_CACHE", 0)  # and every view detected afresh
    eager_eps, eager_rows, eager_frames = go()
    # The grounded boxes a row keeps for the replay are those of frames the step read: where the lazy
    # run read one, both runs recorded the same boxes; everything else is the same.
    lazy_flat, eager_flat = sum(lazy_rows, []), sum(eager_rows, [])
    assert all(a["grounded"] in ([], b["grounded"]) for a, b in zip(lazy_flat, eager_flat, strict=True))
    assert sum(bool(a["grounded"]) for a in lazy_flat) < sum(bool(b["grounded"]) for b in eager_flat)
    def rest(rows):
        return [{k: v for k, v in r.items() if k != "grounded"} for r in rows]

    assert lazy_eps == eager_eps and rest(lazy_flat) == rest(eager_flat)
    n_steps = sum(len(r) for r in lazy_rows)
    assert eager_frames == n_steps  # the first frame, then one per step but the last (Stop / done)
    # Interaction subtasks read no frame while walking; a view seen again is not detected again.
    assert 0 < lazy_frames < eager_frames


def test_stale_detections_are_refused(generated_root):
    from stages.alfred.reader import load_trajectory
    from stages.world import Simulator, load_alfred_scene

    s = spec(generated_root)
    w = R.Worker(s)
    root = R.locate(s.alfred)
    task, _ = R.episode_list(root, s.split)[0]
    sim = Simulator(load_alfred_scene(load_trajectory(root.traj_path(s.split, task), s.split, task), root.root))
    dets = R._LazyDetections(w, sim)
    sim.step("RotateLeft")
    with pytest.raises(RuntimeError, match="read at step 1"):
        len(dets)
    assert w.frames_detected == 0


def test_detector_classes_are_the_worlds(generated_root, monkeypatch):
    from stages.alfred.reader import load_trajectory

    s = spec(generated_root)
    few = R.split_tasks(R.locate(s.alfred), s.split)[:: 40]  # a few tasks keep the test short
    monkeypatch.setattr(R, "split_tasks", lambda root, split: few)
    root = R.locate(s.alfred)
    shown: set[str] = set()
    for task in R.split_tasks(root, s.split):
        traj = load_trajectory(root.traj_path(s.split, task), s.split, task)
        shown |= R.scene_classes(traj, root.root) | {o.object_type for o in traj.scene.object_poses}
    classes = ["__background__", *sorted(shown)]
    R._check_detector_classes("ck.pt", classes, s)  # layout-only types (a Lamp nobody places) not needed
    with pytest.raises(MtrackError, match=r"ck.pt: field 'classes'.*lacks 1 .*\(Fridge\)"):
        R._check_detector_classes("ck.pt", [c for c in classes if c != "Fridge"], s)
