# The ALFRED pipeline: the CPU recipe on a real ALFRED copy, every stage of the top-level dvc.yaml
# (dvc.yaml here is a link to it) run from this folder with this folder's params.yaml. `make alfred`
# links ./alfred to the copy ($MTRACK_ALFRED, else ../shared/alfred beside the checkout) and runs
# `dvc repro` here. Paths are relative to this folder.
repo: ../..                    # the checkout
alfred_copy: alfred            # the link to the ALFRED copy (json_2.1.0/, splits/oct21.json, layouts/)
root: alfred                   # the ALFRED-format root the stages after prepare read
root_dep: data/prepare         # the prepared tables change whenever the copy's trajectories do
plan: data/prepare/actions.parquet
generated: {}                  # no generated world
detect_minutes: 60             # the full CPU recipe (params detect.train)
detect_score_frames: 0         # every valid_seen frame
binary_heads: [lstm, vlnbert]
# Every evaluation row of `mtrack report ablation` (and the 2x2's and results' runs) for both agents
# on both validation splits, all episodes. A row: its run's name after <split>-<agent>-, the test
# tracker, the agent's training (tracking off / on) and its model file in the agent's folder;
# model_imitation.pt is the imitation phase's best (the "imitation only" row).
learned_splits: [valid_seen, valid_unseen]
evaluate_options: ""
learned_oracle:
  - {name: none-oracle-imitation, tracker: none, training: "off", model: model_imitation.pt}
  - {name: none-oracle, tracker: none, training: "off", model: model.pt}
  - {name: proactive-oracle-trained-off, tracker: proactive, training: "off", model: model.pt}
  - {name: none-oracle-trained-on, tracker: none, training: "on", model: model.pt}
  - {name: binary-oracle, tracker: binary, training: "on", model: model.pt}
  - {name: passive-oracle, tracker: passive, training: "on", model: model.pt}
  - {name: proactive-oracle, tracker: proactive, training: "on", model: model.pt}
  - {name: gt-oracle, tracker: gt, training: "on", model: model.pt}
learned_detector:
  - {name: none-detector, tracker: none, training: "off", model: model.pt}
  - {name: binary-detector, tracker: binary, training: "on", model: model.pt}
  - {name: passive-detector, tracker: passive, training: "on", model: model.pt}
  - {name: proactive-detector, tracker: proactive, training: "on", model: model.pt}
  - {name: gt-detector, tracker: gt, training: "on", model: model.pt}
