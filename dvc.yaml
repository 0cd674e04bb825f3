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
