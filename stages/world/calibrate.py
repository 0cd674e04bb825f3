"""Calibrate the per-type box table against ALFRED's own 2-D boxes (train trajectories only).

Every interaction in ALFRED records ``discrete_action.args.bbox``: the target's box in the
300x300 frame as AI2-THOR rendered it from the expert's pose. The objectId gives the target's
pivot, ``object_poses`` its yaw, and dead-reckoning from ``init_action`` the camera. For the first
interaction with each object that has not been moved yet, the projection of a box of extent
(sx, sy, sz) around the pivot must match that bbox. Per type, a robust (Huber) Gauss-Newton fit
of the log-extents, with a weak prior pulling towards the hand-made table (so a dimension the
views never constrain keeps its table value), gives the extents; the free vertical offset of a
second fit picks where the pivot sits on the box (bottom, centre or top).

``mtrack world calibrate`` writes the result to stages/world/fitted_extents.py (code-derived
constants, committed); stages/world/objects.py applies it to the types the fit covers.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from stages.alfred.reader import load_trajectory, locate, split_tasks
from stages.artifacts import atomic_path
from stages.world.objects import BOTTOM, CENTER, HAND_TYPES, TOP, id_position, object_id, type_of_id
from stages.world.render.camera import CAMERA_HEIGHT
from stages.world.scene import GRID

# Static types whose world box is just the table's extent at their id (no reconstruction
# heuristics reshape them), so ALFRED's boxes of them calibrate the table directly. Not the
# coffee machine: the mug under its spout sits inside its bbox, which a solid box would hide.
COMPACT_FIXTURES = frozenset({"DeskLamp", "Faucet", "GarbageCan", "HandTowelHolder", "Microwave",
                              "Safe", "Toaster", "Toilet", "ToiletPaperHanger", "TowelHolder"})
IMG, FOV = 300, 60.0  # the frame ALFRED's boxes are measured in
_OFFSETS = {BOTTOM: 0.5, CENTER: 0.0, TOP: -0.5}  # box centre above the pivot, in box heights


@dataclass(frozen=True)
class TypeFit:
    """One type's fitted box: extent (x, y, z at rotation 0), where the pivot sits, and figures."""

    object_type: str
    extent: tuple[float, float, float]
    anchor: str
    n: int  # samples
    err_table: float  # median |edge error| in pixels with the hand table
    err_fit: float  # ... with the fitted box


def collect_samples(alfred_root: str | os.PathLike, split: str = "train") -> pd.DataFrame:
    """One row per first interaction with a not-yet-moved object: camera pose, the target's
    pivot and yaw (NaN for static objects) and ALFRED's bbox."""
    if split != "train":
        raise ValueError("calibrate on train only: the validation splits measure the world")
    root = locate(alfred_root)
    rows: list[dict] = []
    for task in split_tasks(root, split):
        traj = load_trajectory(root.traj_path(split, task), split, task)
        rows.extend(_trajectory_samples(traj))
    return pd.DataFrame(rows)


def _trajectory_samples(traj) -> list[dict]:
    init = traj.scene.init_action
    x, z, y = float(init["x"]), float(init["z"]), float(init.get("y", 0.9))
    rot, hor = int(round(float(init["rotation"]))) % 360, int(round(float(init["horizon"])))
    yaws = {object_id(op.object_type, *op.position): float(op.rotation[1]) for op in traj.scene.object_poses}
    moved: set[str] = set()
    out = []
    for a in traj.low_actions:
        if a.action == "MoveAhead":
            x += GRID * round(math.sin(math.radians(rot)))
            z += GRID * round(math.cos(math.radians(rot)))
        elif a.action in ("RotateLeft", "RotateRight"):
            rot = (rot + (90 if a.action == "RotateRight" else -90)) % 360
        elif a.action in ("LookUp", "LookDown"):
            hor += 15 if a.action == "LookDown" else -15
        else:
            tgt = a.receptacle_object_id if a.action == "PutObject" else a.object_id
            if tgt and a.bbox is not None and "Sliced_" not in tgt and tgt not in moved:
                try:
                    px, py, pz = id_position(tgt)
                except ValueError:
                    px = None
                if px is not None:
                    out.append(dict(object_type=type_of_id(tgt), x=x, y=y, z=z, rot=rot, hor=hor, px=px, py=py,
                                    pz=pz, yaw=yaws.get(tgt, math.nan), bx0=a.bbox[0], by0=a.bbox[1],
                                    bx1=a.bbox[2], by1=a.bbox[3]))
            if a.action in ("PickupObject", "SliceObject") and a.object_id:
                moved.add(a.object_id)
    return out


def predict_boxes(d: pd.DataFrame, extent: np.ndarray, offset: float) -> tuple[np.ndarray, ...]:
    """Projected (x0, y0, x1, y1) of each sample's box and its nearest corner depth; ``offset`` is
    the box centre's height above the pivot. Static objects (NaN yaw) face the agent that used
    them, as the reconstruction orients them (stages/world/reconstruct/pivots.py)."""
    yaw = np.where(np.isnan(d["yaw"].to_numpy()), np.where(d["rot"].to_numpy() % 180 == 0, 0.0, 90.0), d["yaw"].to_numpy())
    r = np.radians(yaw)
    c, s = np.abs(np.cos(r)), np.abs(np.sin(r))
    sx, sy, sz = extent
    half = np.stack([(sx * c + sz * s) / 2, np.full_like(c, sy / 2), (sx * s + sz * c) / 2], 1)
    center = np.stack([d["px"].to_numpy(), d["py"].to_numpy() + offset, d["pz"].to_numpy()], 1)
    rot, hor = np.radians(d["rot"].to_numpy(float)), np.radians(d["hor"].to_numpy(float))
    sr, cr, sh, ch = np.sin(rot), np.cos(rot), np.sin(hor), np.cos(hor)
    fwd = np.stack([sr * ch, -sh, cr * ch], 1)
    up = np.stack([sr * sh, ch, cr * sh], 1)
    right = np.stack([cr, np.zeros_like(cr), -sr], 1)
    cam = np.stack([d["x"].to_numpy(), d["y"].to_numpy() + CAMERA_HEIGHT, d["z"].to_numpy()], 1)
    focal = (IMG / 2) / math.tan(math.radians(FOV) / 2)
    xs, ys, zs = [], [], []
    for sign in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T:
        p = center + sign * half - cam
        zz = (p * fwd).sum(1)
        zc = np.maximum(zz, 0.02)
        xs.append(IMG / 2 + focal * (p * right).sum(1) / zc)
        ys.append(IMG / 2 - focal * (p * up).sum(1) / zc)
        zs.append(zz)
    xs, ys, zs = np.array(xs), np.array(ys), np.array(zs)
    return xs.min(0), ys.min(0), xs.max(0), ys.max(0), zs.min(0)


def edge_residuals(d: pd.DataFrame, extent: np.ndarray, offset: float) -> np.ndarray:
    """(4N,) predicted minus observed box edges in pixels; an observed edge on the frame's border
    only says the box reaches at least that far (a one-sided residual)."""
    x0, y0, x1, y1, _ = predict_boxes(d, extent, offset)
    out = []
    for pred, obs, low in ((x0, d["bx0"], True), (y0, d["by0"], True), (x1, d["bx1"] + 1, False), (y1, d["by1"] + 1, False)):
        obs = obs.to_numpy(float)
        if low:
            out.append(np.where(obs <= 0, np.maximum(pred, 0.0), pred - obs))
        else:
            out.append(np.where(obs >= IMG - 1, np.minimum(pred - IMG, 0.0), pred - obs))
    return np.concatenate(out)


def _fit(d: pd.DataFrame, extent0: np.ndarray, offset_of, free_offset: bool, huber: float, prior_px: float,
         iters: int = 40) -> tuple[np.ndarray, float]:
    """Robust Gauss-Newton (IRLS, Levenberg-damped) on log-extents (+ a free offset)."""
    lo, hi = np.log(extent0 * 0.2), np.log(extent0 * 2.5)
    theta = np.concatenate([np.log(extent0), [offset_of(extent0)]]) if free_offset else np.log(extent0)

    def unpack(th):
        ext = np.exp(th[:3])
        return ext, (th[3] if free_offset else offset_of(ext))

    def resid(th):
        ext, off = unpack(th)
        r = edge_residuals(d, ext, off)
        prior = prior_px * (th[:3] - np.log(extent0))
        return r, prior

    lam = 1e-2
    for _ in range(iters):
        r, pr = resid(theta)
        w = np.where(np.abs(r) <= huber, 1.0, huber / np.maximum(np.abs(r), 1e-9))
        cost = float((w * r * r).sum() + (pr * pr).sum())
        jac = np.empty((len(r), len(theta)))
        jp = np.zeros((3, len(theta)))
        jp[:, :3] = np.eye(3) * prior_px
        for k in range(len(theta)):
            e = np.zeros_like(theta)
            e[k] = 1e-4
            jac[:, k] = (resid(theta + e)[0] - r) / 1e-4
        a = jac.T @ (w[:, None] * jac) + jp.T @ jp
        g = jac.T @ (w * r) + jp.T @ pr
        step = np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-9), -g)
        cand = theta + step
        cand[:3] = np.clip(cand[:3], lo, hi)
        r2, pr2 = resid(cand)
        if float((w * r2 * r2).sum() + (pr2 * pr2).sum()) < cost:
            theta, lam = cand, lam * 0.3
            if np.abs(step).max() < 1e-5:
                break
        else:
            lam *= 10.0
    ext, off = unpack(theta)
    return ext, off


def fit_type(d: pd.DataFrame, object_type: str, extent0: tuple[float, float, float], anchor0: str,
             huber: float = 3.0, prior_px: float = 5.0) -> TypeFit:
    """Fit one type's extent: a free-offset fit chooses the anchor, an anchored fit the extent."""
    e0 = np.asarray(extent0, dtype=np.float64)
    d = d[predict_boxes(d, e0, _OFFSETS[anchor0] * e0[1])[4] > 0.05]  # boxes clearly in front of the camera
    ext_free, off = _fit(d, e0, lambda e: _OFFSETS[anchor0] * e[1], True, huber, prior_px)
    # The pivot's place on the box: the anchor nearest the free fit's offset, among those that
    # keep most boxes above the floor (a toilet's pivot is at its foot, whatever its bbox says).
    bottoms = {k: float(np.median(d["py"])) + (_OFFSETS[k] - 0.5) * ext_free[1] for k in _OFFSETS}
    allowed = [k for k in _OFFSETS if bottoms[k] >= -0.02] or [BOTTOM]
    anchor = min(allowed, key=lambda k: abs(off - _OFFSETS[k] * ext_free[1]))
    ext, _ = _fit(d, e0, lambda e: _OFFSETS[anchor] * e[1], False, huber, prior_px)
    err0 = float(np.median(np.abs(edge_residuals(d, e0, _OFFSETS[anchor0] * e0[1]))))
    err = float(np.median(np.abs(edge_residuals(d, ext, _OFFSETS[anchor] * ext[1]))))
    return TypeFit(object_type, tuple(round(float(v), 3) for v in ext), anchor, len(d), round(err0, 2), round(err, 2))


def fit_table(samples: pd.DataFrame, min_samples: int = 20, huber: float = 3.0, prior_px: float = 5.0,
              max_samples: int = 2000, seed: int = 0) -> list[TypeFit]:
    """Fits for every pickupable type and compact fixture with enough samples that beat the table."""
    fits = []
    for t, d in sorted(samples.groupby("object_type"), key=lambda kv: kv[0]):
        info = HAND_TYPES.get(t)
        if info is None or not (info.pickupable or t in COMPACT_FIXTURES) or len(d) < min_samples:
            continue
        if len(d) > max_samples:
            d = d.sample(max_samples, random_state=seed)
        f = fit_type(d, t, info.extent, info.anchor, huber, prior_px)
        if f.n >= min_samples and f.err_fit < f.err_table:
            fits.append(f)
    return fits


def write_module(fits: list[TypeFit], path: str | os.PathLike, n_samples: int) -> Path:
    """Write the fits as a Python module of constants (FITTED: type -> (extent, anchor))."""
    lines = [
        '"""Per-type box extents fitted to ALFRED\'s train bboxes. Generated by `mtrack world calibrate`',
        '(stages/world/calibrate.py); do not edit by hand. Columns: extent (x, y, z m), anchor, samples,',
        'median |edge error| px with the hand table -> with the fit."""',
        "",
        f"N_SAMPLES = {n_samples}",
        "",
        "FITTED: dict[str, tuple[tuple[float, float, float], str]] = {",
    ]
    for f in fits:
        lines.append(f'    "{f.object_type}": ({f.extent!r}, "{f.anchor}"),  # n={f.n}, {f.err_table} -> {f.err_fit} px')
    lines.append("}")
    path = Path(path)
    with atomic_path(path, ".py") as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    return path


def run(params, alfred_root: str | os.PathLike, out_path: str | os.PathLike) -> tuple[Path, list[TypeFit]]:
    """Collect train samples, fit (``params``: WorldParams' calibrate_* fields), write the module."""
    samples = collect_samples(alfred_root, "train")
    fits = fit_table(samples, params.calibrate_min_samples, params.calibrate_huber_px, params.calibrate_prior_px)
    return write_module(fits, out_path, len(samples)), fits
