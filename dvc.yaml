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
