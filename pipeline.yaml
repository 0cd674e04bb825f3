# What this folder's pipeline (`make demo`) runs: dvc.yaml holds every pipeline's stage definitions
# and reads this file for what differs between them (pipelines/alfred/pipeline.yaml is the ALFRED
# pipeline's). Paths are relative to this folder.
repo: .                        # the checkout
alfred_copy: ../shared/alfred  # real ALFRED, for the prepare stage (`dvc repro prepare`; not in the demo)
root: data/generated           # the ALFRED-format root the stages after generate read
root_dep: data/generated       # what stands for it among those stages' dependencies
plan: data/generated/actions.parquet
generated:                     # the generated world, built by the generate stage
  generated: data/generated
detect_minutes: 3              # detector training's wall-clock cap (the full CPU recipe: 60)
detect_score_frames: 200       # valid_seen frames the detector is scored on (0 = all)
binary_heads: []               # agents (trained with tracking) that get a binary head
# The learned agents' evaluation runs: 30 valid_unseen episodes each; trained without tracking and
# run without it, trained with tracking and run with proactive M-Track (the builder's milestones).
learned_splits: [valid_unseen]
evaluate_options: --sample 30
learned_oracle:
  - {name: none-oracle, tracker: none, training: "off", model: model.pt}
  - {name: proactive-oracle, tracker: proactive, training: "on", model: model.pt}
learned_detector: []
