# Every pipeline's stages, defined once. This folder's pipeline is the embedded default (`make demo`:
# a generated ALFRED-format world in data/generated, so a fresh machine needs no download; `dvc repro
# prepare` reads the real ALFRED copy beside the checkout into data/prepare). pipelines/alfred/dvc.yaml
# is a link to this file: the ALFRED pipeline runs these same definitions from its own folder, with
# its own params.yaml. What differs between pipelines is in each folder's pipeline.yaml (the world,
# the recipe's lengths, which runs); paths are relative to the pipeline's folder, ${repo} is the checkout.
# The trainings' and evaluations' outputs are `persist`: DVC leaves them in place and their commands'
# --restart-changed resumes an interrupted stage where it stopped and starts a changed one over.
vars:
  - pipeline.yaml

stages:
  prepare:
    cmd: mtrack prepare --alfred ${alfred_copy} --out data/prepare
    deps:
      - ${alfred_copy}/json_2.1.0
      - ${alfred_copy}/splits/oct21.json
      - ${repo}/stages/alfred
    params:
      - prepare
    outs:
      - data/prepare

  generate:
    # The generated world (only where pipeline.yaml names one).
    foreach: ${generated}
    do:
      cmd: mtrack prepare --generate --out ${item}
      deps:
        - ${repo}/stages/alfred
        - ${repo}/stages/world
      params:
        - prepare
        - generate
      outs:
        - ${item}

  render:
    # Frames along the world's expert trajectories with ground-truth instances: the detector's
    # training (train) and scoring (valid_seen) data (params world: every n-th step, how many).
    cmd: mtrack world render --alfred ${root} --split train --out data/world/render &&
      mtrack world render --alfred ${root} --split valid_seen --out data/world/render
    deps:
      - ${root_dep}
      - ${repo}/stages/world
    params:
      - world
    outs:
      - data/world/render

  tag_train:
    # The milestone builder (BERT-CRF) trained on the world's step sentences; the labels come from
    # the trajectories' metadata (stages/tag/labels.py).
    cmd: mtrack tag train --root ${root} --out data/tag/model
    deps:
      - ${root_dep}
      - ${repo}/stages/tag
    params:
      - tag
    outs:
      - data/tag/model

  tag:
    # Milestones of both validation splits for the tracker, and the builder's entity F1.
    cmd: mtrack tag --split valid_seen --split valid_unseen --root ${root} --model data/tag/model
      --out data/tag && mtrack tag score --split valid_seen --root ${root} --model data/tag/model
      --out data/tag && mtrack tag score --split valid_unseen --root ${root} --model data/tag/model
      --out data/tag
    deps:
      - ${root_dep}
      - data/tag/model
      - ${repo}/stages/tag
    params:
      - tag
    outs:
      - data/tag/milestones.parquet
    metrics:
      - data/tag/score_valid_seen.json:
          cache: false
      - data/tag/score_valid_unseen.json:
          cache: false

  detect_train:
    # The detector (Mask R-CNN + reachability head) on the rendered frames, for detect_minutes of
    # wall-clock time (the full CPU recipe: 60; the demo: 3).
    cmd: mtrack detect train --frames data/world/render --split train --out data/detect/model
      --time-limit ${detect_minutes}
    deps:
      - data/world/render
      - ${repo}/stages/detect
    params:
      - detect
    outs:
      - data/detect/model

  detect:
    # Detections of the valid_seen frames for the tracker and agents, and the detector's scores
    # (on detect_score_frames frames, 0 = all).
    cmd: mtrack detect --split valid_seen --frames data/world/render --checkpoint data/detect/model/checkpoint.pt
      --out data/detect/detections.parquet && mtrack detect score --split valid_seen --frames data/world/render
      --checkpoint data/detect/model/checkpoint.pt --max-frames ${detect_score_frames}
      --out data/detect/score_valid_seen.json
    deps:
      - data/world/render
      - data/detect/model
      - ${repo}/stages/detect
    params:
      - detect
    outs:
      - data/detect/detections.parquet
    metrics:
      - data/detect/score_valid_seen.json:
          cache: false

  evaluate:
    # M-Track on valid_unseen, oracle perception: the expert (its SR is the replay success rate) and
    # the perturbed agent under each tracker mode (the scripted ablation table).
    foreach:
      - {agent: expert, tracker: none}
      - {agent: perturbed, tracker: none}
      - {agent: perturbed, tracker: passive}
      - {agent: perturbed, tracker: proactive}
      - {agent: perturbed, tracker: gt}
    do:
      cmd: mtrack evaluate --split valid_unseen --agent ${item.agent} --tracker ${item.tracker}
        --perception oracle --alfred ${root} --milestones data/tag/milestones.parquet --restart-changed
      deps:
        - ${root_dep}
        - data/tag/milestones.parquet
        - ${repo}/stages/track
        - ${repo}/stages/agents
        - ${repo}/stages/evaluate
        - ${repo}/stages/world
        - ${repo}/mtrack_cli/evaluate.py
      params:
        - track
        - agents
        - evaluate
        - world
      outs:
        - data/evaluate/valid_unseen-${item.agent}-${item.tracker}-oracle:
            persist: true

  imitation:
    # The learned agents' imitation data: the world's expert trajectories replayed, one row per
    # expert step (what the policy would see, what the expert did), built once for every agent.
    cmd: mtrack train-agent --agent lstm --data-only --alfred ${root} --data data/agents/imitation
    deps:
      - ${root_dep}
      - ${repo}/stages/agents/learned
      - ${repo}/stages/world
    params:
      - train_agent.imitation
      - world
    outs:
      - data/agents/imitation

  train_agent:
    # LSTM-L and VLN-BERT-L, each trained without and with M-Track (imitation, then A2C), selected on
    # a fixed valid_seen sample. model_imitation.pt, the imitation phase's best, is the ablation's
    # "imitation only" agent (what --updates 0 would train: the same phase, seeds and data).
    foreach:
      - {agent: lstm, tracking: "off"}
      - {agent: lstm, tracking: "on"}
      - {agent: vlnbert, tracking: "off"}
      - {agent: vlnbert, tracking: "on"}
    do:
      cmd: mtrack train-agent --agent ${item.agent} --tracking ${item.tracking} --alfred ${root}
        --data data/agents/imitation --out data/agents/${item.agent}-tracking-${item.tracking} --restart-changed
      deps:
        - data/agents/imitation
        - ${root_dep}
        - ${repo}/stages/agents
        - ${repo}/stages/track
        - ${repo}/stages/evaluate
      params:
        - train_agent
        - world
        - track
      outs:
        - data/agents/${item.agent}-tracking-${item.tracking}/model.pt:
            persist: true
        - data/agents/${item.agent}-tracking-${item.tracking}/model_imitation.pt:
            persist: true
        - data/agents/${item.agent}-tracking-${item.tracking}/checkpoint.pt:
            persist: true
        - data/agents/${item.agent}-tracking-${item.tracking}/curves.png
      metrics:
        - data/agents/${item.agent}-tracking-${item.tracking}/metrics.json:
            cache: false
      plots:
        - data/agents/${item.agent}-tracking-${item.tracking}/curves.csv:
            cache: false
            x: seconds
            y: valid_sr

  binary:
    # The binary-classifier baseline's head on the state of each agent in binary_heads (trained
    # with tracking), beside its model: tracker binary's input.
    foreach: ${binary_heads}
    do:
      cmd: mtrack train-agent --agent ${item} --binary --alfred ${root} --data data/agents/imitation
        --out data/agents/${item}-tracking-on
      deps:
        - data/agents/${item}-tracking-on/model.pt
        - data/agents/imitation
        - ${root_dep}
        - ${repo}/stages/agents
      params:
        - train_agent.binary
        - train_agent.imitation
        - world
      outs:
        - data/agents/${item}-tracking-on/binary.pt
      metrics:
        - data/agents/${item}-tracking-on/binary_metrics.json:
            cache: false

  evaluate_learned:
    # The learned agents with oracle perception: each row of learned_oracle on each split of
    # learned_splits. A row names its test tracker, the agent's training (tracking off / on) and
    # model file; its run is <split>-<agent>-<row name>. The agent's folder (a dependency) holds the
    # model and, for tracker binary, the head.
    matrix:
      split: ${learned_splits}
      agent: [lstm, vlnbert]
      row: ${learned_oracle}
    cmd: mtrack evaluate --split ${item.split} --agent ${item.agent} --tracker ${item.row.tracker}
      --perception oracle --alfred ${root} --milestones data/tag/milestones.parquet
      --checkpoint data/agents/${item.agent}-tracking-${item.row.training}/${item.row.model}
      --run ${item.split}-${item.agent}-${item.row.name} ${evaluate_options} --restart-changed
    deps:
      - ${root_dep}
      - data/tag/milestones.parquet
      - data/agents/${item.agent}-tracking-${item.row.training}
      - ${repo}/stages/track
      - ${repo}/stages/agents
      - ${repo}/stages/evaluate
    params:
      - track
      - evaluate
      - world
    outs:
      - data/evaluate/${item.split}-${item.agent}-${item.row.name}:
          persist: true

  evaluate_detector:
    # The same with detector perception (the detector trained on this world's renders, run with
    # params detect's inference settings): the rows of learned_detector.
    matrix:
      split: ${learned_splits}
      agent: [lstm, vlnbert]
      row: ${learned_detector}
    cmd: mtrack evaluate --split ${item.split} --agent ${item.agent} --tracker ${item.row.tracker}
      --perception detector --detector-checkpoint data/detect/model/checkpoint.pt --alfred ${root}
      --milestones data/tag/milestones.parquet
      --checkpoint data/agents/${item.agent}-tracking-${item.row.training}/${item.row.model}
      --run ${item.split}-${item.agent}-${item.row.name} ${evaluate_options} --restart-changed
    deps:
      - ${root_dep}
      - data/tag/milestones.parquet
      - data/agents/${item.agent}-tracking-${item.row.training}
      - data/detect/model
      - ${repo}/stages/track
      - ${repo}/stages/agents
      - ${repo}/stages/evaluate
      - ${repo}/stages/detect
    params:
      - track
      - evaluate
      - world
      - detect
    outs:
      - data/evaluate/${item.split}-${item.agent}-${item.row.name}:
          persist: true

  report:
    # The paper's tables from every run under data/evaluate and the builder's scores (`make demo`
    # then prints results and errors); the plan tells the current subtask's objects from others.
    cmd: mtrack report all --plan ${plan}
    deps:
      - data/evaluate
      - data/tag/score_valid_seen.json
      - data/tag/score_valid_unseen.json
      - ${plan}
      - ${repo}/stages/report
      - ${repo}/mtrack_cli/report.py
    params:
      - report
    outs:
      - data/report/results.md
      - data/report/results.png
      - data/report/errors.md
      - data/report/errors.png
      - data/report/2x2.md
      - data/report/2x2.png
      - data/report/gains.md
      - data/report/gains.png
      - data/report/ablation.md
      - data/report/ablation.png
      - data/report/tasks.md
      - data/report/tasks.png
      - data/report/builder.md
      - data/report/builder.png
    plots:
      - data/report/results.csv:
          cache: false
          x: model
          y: unseen_SR
          template: bar_horizontal
      - data/report/ablation.csv:
          cache: false
          x: tracker
          y: unseen_SR
          template: bar_horizontal
      - data/report/errors.csv:
          cache: false
          x: row
          template: bar_horizontal
      - data/report/tasks.csv:
          cache: false
          x: name
          template: bar_horizontal
      - data/report/builder.csv:
          cache: false
          x: target_type
          y: valid_unseen_ours
          template: bar_horizontal
      - data/report/2x2.csv:
          cache: false
          x: train
          template: bar_horizontal
      - data/report/gains.csv:
          cache: false
          x: run
          y: SR_diff
          template: bar_horizontal

  report_html:
    # One offline page of every table, plot and episode (data/report/index.html), with animated
    # replays of a few episodes: a success of each of three runs and the first episode of each error kind.
    cmd: mtrack report html --plan ${plan} --videos demo
    deps:
      - data/evaluate
      - ${root_dep}
      - data/tag/score_valid_seen.json
      - data/tag/score_valid_unseen.json
      - ${repo}/stages/report
      - ${repo}/stages/world
      - ${repo}/mtrack_cli/report.py
    params:
      - report
    outs:
      - data/report/index.html
      - data/report/plots
      - data/report/episodes
