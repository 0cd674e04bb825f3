# The pipeline. `dvc repro` (make demo) runs the embedded default: a generated ALFRED-format world
# in data/generated, so a fresh machine needs no download. `dvc repro prepare` reads the real
# ALFRED copy beside the checkout (../shared/alfred) into data/prepare.
stages:
  prepare:
    cmd: mtrack prepare --alfred ../shared/alfred --out data/prepare
    deps:
      - ../shared/alfred/json_2.1.0
      - ../shared/alfred/splits/oct21.json
      - stages/alfred
    params:
      - prepare
    outs:
      - data/prepare

  generate:
    cmd: mtrack prepare --generate --out data/generated
    deps:
      - stages/alfred
      - stages/world
    params:
      - prepare
      - generate
    outs:
      - data/generated

  render:
    # Frames along the generated world's expert trajectories with ground-truth instances: the
    # detector's training (train) and scoring (valid_seen) data.
    cmd: mtrack world render --alfred data/generated --split train --out data/world/render &&
      mtrack world render --alfred data/generated --split valid_seen --out data/world/render
    deps:
      - data/generated
      - stages/world
    params:
      - world
    outs:
      - data/world/render

  tag_train:
    # The milestone builder (BERT-CRF) trained on the generated world's step sentences; the
    # labels come from the trajectories' metadata (stages/tag/labels.py).
    cmd: mtrack tag train --root data/generated --out data/tag/model
    deps:
      - data/generated
      - stages/tag
    params:
      - tag
    outs:
      - data/tag/model

  tag:
    # Milestones of both validation splits for the tracker, and the builder's entity F1.
    cmd: mtrack tag --split valid_seen --split valid_unseen --root data/generated --model data/tag/model
      --out data/tag && mtrack tag score --split valid_seen --root data/generated --model data/tag/model
      --out data/tag && mtrack tag score --split valid_unseen --root data/generated --model data/tag/model
      --out data/tag
    deps:
      - data/generated
      - data/tag/model
      - stages/tag
    params:
      - tag
    outs:
      - data/tag/milestones.parquet
    metrics:
      - data/tag/score_valid_seen.json:
          cache: false
      - data/tag/score_valid_unseen.json:
          cache: false
