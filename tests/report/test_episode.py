"""`mtrack report episode` and `mtrack report html` on real runs of the generated world: the replay
reproduces what was recorded, and the page works in a real (headless) Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest
from PIL import Image
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.actions import STOP
from stages.artifacts import Schema, read_table, write_table
from stages.errors import MtrackError
from stages.evaluate.recorded import REPLAY_COLUMNS, box_of, boxes, rle_decode, rle_encode
from stages.evaluate.schemas import EPISODES, STEPS
from stages.report.episode import sheet_steps
from stages.report.fatal import FatalError
from stages.report.inputs import load_steps
from stages.report.replay import load_episode, replay
from tests.commands import one_error_line

pytestmark = pytest.mark.xdist_group("report_episode")
runner = CliRunner()
RUN = "valid_unseen-perturbed-gt-oracle"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def runs(generated_root, tmp_path_factory):
    """The perturbed agent under the plan's tracker (rejections, milestones, grounding) and without."""
    tmp = tmp_path_factory.mktemp("episode_runs")
    params = tmp / "params.yaml"
    params.write_text("agents:\n  p_move_on: 0.4\n  p_wrong_object: 0.4\n  p_wander: 0.02\n  p_collide: 0.02\n")
    for tracker in ("gt", "none"):
        res = runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--agent", "perturbed", "--tracker", tracker,
                                  "--alfred", str(generated_root), "--out", str(tmp / "evaluate"), "--workers", "1",
                                  "--sample", "6", "--params", str(params)])
        assert res.exit_code == 0, res.output
    return tmp / "evaluate"


def test_mask_counts_round_trip_and_boxes():
    rng = np.random.default_rng(0)
    for shape in ((5, 7), (30, 20)):
        for p in (0.0, 0.3, 1.0):
            m = rng.random(shape) < p
            back = rle_decode(rle_encode(m), shape)
            assert back is not None and (back == m).all()
    assert rle_encode(None) == "" and rle_decode("", (3, 3)) is None
    with pytest.raises(ValueError, match="the frame is 3x4|do not decode"):
        rle_decode(rle_encode(np.ones((5, 5), bool)), (3, 4))
    m = np.zeros((10, 10), bool)
    m[2:5, 3:9] = True
    assert box_of(m) == [3, 2, 9, 5] and box_of(np.zeros((4, 4), bool)) == []
    assert boxes([1, 2, 3, 4, 5, 6, 7, 8]) == [(1, 2, 3, 4), (5, 6, 7, 8)]


def test_the_contact_sheet_keeps_the_ends_the_fatal_step_and_spreads_the_rest():
    rows = [{"action": "MoveAhead", "success": i % 3 != 0, "verdict": ""} for i in range(200)]
    fe = FatalError("navigation", "collision", 0, 77, 150)
    picked = sheet_steps(rows, fe, n=20)
    assert len(picked) == 20 and {0, 77, 150, 199} <= set(picked)
    assert max(picked[1:-1]) > 150 and min(picked[1:]) < 30, "not only the first failed moves"
    assert sheet_steps(rows[:7], fe, n=20) == list(range(7))


def test_the_runner_records_what_the_replay_needs(runs):
    steps = read_table(runs / RUN / "steps.parquet", STEPS)
    inter = steps[steps["action"].isin(["PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
                                        "ToggleObjectOff", "SliceObject"])]
    assert len(inter) and inter["mask"].map(len).gt(0).all(), "every interaction keeps its mask"
    assert steps.loc[~steps.index.isin(inter.index), "mask"].map(len).eq(0).all()
    # Under the plan's tracker one segment is fed at a time, and its checklist has one entry per target.
    assert steps["fed"].map(len).eq(1).mean() > 0.5
    targets = steps["milestone"].str.split(":").str[2].str.split(",").map(len)
    assert (steps["checklist"].map(len) == targets).all()
    assert steps["grounded"].map(len).gt(0).any()
    assert (steps["rejected_boxes"].map(len) == 4 * steps["rejected"].map(len)).all()


def test_replay_reproduces_every_recorded_episode(runs):
    for run in (RUN, "valid_unseen-perturbed-none-oracle"):
        eps = read_table(runs / run / "episodes.parquet", EPISODES)
        steps = read_table(runs / run / "steps.parquet", STEPS)
        if run == RUN:
            assert eps["success"].any() and not eps["success"].all(), "both outcomes are replayed"
        for row in eps.itertuples():
            ep = load_episode(runs / run, row.task, row.repeat_idx, eps, steps)
            frames = list(replay(ep))  # the success and step checks run once the last step is replayed
            assert len(frames) == len(ep.steps)
            assert sum(str(f.row["action"]) != STOP for f in frames) == row.steps
            assert all(f.rgb.shape == (300, 300, 3) for f in frames)


def _copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_a_replay_that_diverges_is_an_error_and_writes_nothing(runs, tmp_path):
    run = _copy_run(runs / RUN, tmp_path / "evaluate" / RUN)
    steps = read_table(run / "steps.parquet", STEPS)
    eps = read_table(run / "episodes.parquet", EPISODES)
    task, rep = eps.iloc[0]["task"], int(eps.iloc[0]["repeat_idx"])
    mine = steps[(steps["task"] == task) & (steps["repeat_idx"] == rep)]
    first_move = mine.index[mine["action"] == "MoveAhead"][0]
    steps.loc[first_move, "action"] = "RotateLeft"  # the recorded pose after it no longer follows
    write_table(steps, run / "steps.parquet", STEPS)
    res = runner.invoke(app, ["report", "episode", RUN, task, "--repeat", str(rep), "--evaluate-dir",
                              str(tmp_path / "evaluate"), "--plan", "none", "--out", str(tmp_path / "out")])
    line = one_error_line(res)
    assert "steps.parquet" in line and f"step {int(steps.loc[first_move, 't'])}" in line and "replay gives" in line
    assert not (tmp_path / "out").exists()


def test_episode_command_writes_the_animation_and_sheet(runs, generated_root, tmp_path):
    eps = read_table(runs / RUN / "episodes.parquet", EPISODES)
    row = eps[~eps["success"]].iloc[0]
    res = runner.invoke(app, ["report", "episode", RUN, str(row["task"]).split("/")[1], "--repeat",
                              str(int(row["repeat_idx"])), "--evaluate-dir", str(runs), "--plan",
                              str(generated_root / "actions.parquet"), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    gif = next((tmp_path / RUN).glob("*.gif"))
    n_steps = len(load_episode(runs / RUN, str(row["task"]), int(row["repeat_idx"])).steps)
    with Image.open(gif) as im:
        assert im.n_frames == n_steps
        assert im.size[0] > 800
    with Image.open(next((tmp_path / RUN).glob("*_sheet.png"))) as sheet:
        assert sheet.size[0] > 1000 and sheet.size[1] > 200
    assert f"{n_steps} steps replayed as recorded" in res.output


def test_mp4_without_an_encoder_says_what_is_missing(runs, tmp_path, monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    res = runner.invoke(app, ["report", "episode", RUN, "x", "--format", "mp4", "--evaluate-dir", str(runs),
                              "--out", str(tmp_path)])
    assert "ffmpeg" in one_error_line(res)
    res = runner.invoke(app, ["report", "episode", RUN, "x", "--format", "webm", "--evaluate-dir", str(runs)])
    assert "--format" in one_error_line(res)


def test_a_v1_steps_table_serves_the_tables_but_not_the_replay(runs, tmp_path):
    run = _copy_run(runs / RUN, tmp_path / "evaluate" / RUN)
    v1 = Schema(STEPS.name, 1, {c: t for c, t in STEPS.columns.items() if c not in REPLAY_COLUMNS})
    steps = read_table(run / "steps.parquet", STEPS).drop(columns=list(REPLAY_COLUMNS))
    write_table(steps, run / "steps.parquet", v1)
    assert len(load_steps(run)) == len(steps)  # the report's classifier columns
    with pytest.raises(MtrackError, match=r"column 'mask' is missing: the file is evaluate.steps/v1"):
        read_table(run / "steps.parquet", STEPS)
    eps = read_table(run / "episodes.parquet", EPISODES)
    res = runner.invoke(app, ["report", "episode", RUN, str(eps.iloc[0]["task"]), "--repeat",
                              str(int(eps.iloc[0]["repeat_idx"])), "--evaluate-dir", str(tmp_path / "evaluate"),
                              "--plan", "none", "--out", str(tmp_path / "out")])
    assert "evaluate.steps/v1" in one_error_line(res)
    other = Schema(STEPS.name, 7, {"t": pa.int32()})
    write_table(pd.DataFrame({"t": [0]}), tmp_path / "v7.parquet", other)
    with pytest.raises(MtrackError, match="is evaluate.steps/v7, expected evaluate.steps/v2"):
        read_table(tmp_path / "v7.parquet", STEPS)


@pytest.fixture(scope="module")
def page(runs, generated_root, tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    res = runner.invoke(app, ["report", "html", "--evaluate-dir", str(runs), "--plan",
                              str(generated_root / "actions.parquet"), "--tag-dir", str(out / "no_tag"),
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_html_lists_every_episode_with_a_page(page, runs):
    text = (page / "index.html").read_text()
    for table in ("results", "errors", "ablation", "tasks"):
        assert f'data-table="{table}"' in text and (page / "plots" / f"{table}.png").is_file()
    links = re.findall(r'<a href="(episodes/[^"]+\.html)">', text)
    n = sum(len(read_table(runs / r / "episodes.parquet", EPISODES)) for r in (RUN, "valid_unseen-perturbed-none-oracle"))
    assert len(links) == n and all((page / link).is_file() for link in links)
    animated = [p for p in links if 'class="episode-video"' in (page / p).read_text()]
    assert animated, "the demo selection animates some episodes"
    for p in animated:
        src = re.search(r'class="episode-video" src="([^"]+)"', (page / p).read_text()).group(1)
        assert (page / p).parent.joinpath(src).is_file()
    assert "http://" not in text and "https://" not in text  # every asset local


def _chromium(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--no-first-run", "--disable-extensions", *args], capture_output=True, text=True,
                          timeout=120, check=False)


@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian: apt-get install chromium; "
                                             "`make test` installs it)")
def test_the_page_in_headless_chromium(page, tmp_path):
    index = (page / "index.html").resolve().as_uri()
    dom = _chromium("--dump-dom", index).stdout
    rows = re.findall(r'<tr [^>]*data-error="([^"]+)"[^>]*>', dom)
    assert rows and not re.search(r'<tr [^>]*data-error="[^"]+"[^>]*hidden', dom), "no filter: every row shown"
    assert dom.count('<table class="report"') >= 4
    kind = next(k for k in rows if k != "success")
    dom = _chromium("--dump-dom", f"{index}#error={kind}").stdout
    shown = re.findall(r'<tr (?![^>]*hidden)[^>]*data-error="([^"]+)"', dom)
    hidden = re.findall(r'<tr [^>]*data-error="([^"]+)"[^>]*hidden', dom)
    assert shown and set(shown) == {kind}, "the filter leaves only its kind's rows"
    assert hidden and kind not in hidden and len(shown) + len(hidden) == len(rows)
    assert re.search(rf'<span id="shown">{len(shown)}</span>', dom)
    # An animated episode's page shows its animation; a screenshot of it and of the page are kept.
    episode = next(p for p in (page / "episodes").rglob("*.html") if 'class="episode-video"' in p.read_text())
    dom = _chromium("--dump-dom", episode.resolve().as_uri()).stdout
    assert 'class="episode-video"' in dom and '<table class="steps">' in dom
    shot = tmp_path / "index.png"
    res = _chromium(f"--screenshot={shot}", "--window-size=1300,2400", index)
    assert shot.is_file(), res.stderr[-500:]
    with Image.open(shot) as im:
        assert im.size == (1300, 2400) and len(np.unique(np.asarray(im.convert("L")))) > 20
