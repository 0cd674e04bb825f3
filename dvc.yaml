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

  detect_train:
    # The detector (Mask R-CNN + reachability head) on the generated world's rendered frames.
    # The demo caps training at 3 minutes; the full CPU recipe is params detect.train (60 min).
    cmd: mtrack detect train --frames data/world/render --split train --out data/detect/model --time-limit 3
    deps:
      - data/world/render
      - stages/detect
    params:
      - detect
    outs:
      - data/detect/model

  detect:
    # Detections of the valid_seen frames for the tracker and agents, and the detector's scores.
    cmd: mtrack detect --split valid_seen --frames data/world/render --checkpoint data/detect/model/checkpoint.pt
      --out data/detect/detections.parquet && mtrack detect score --split valid_seen --frames data/world/render
      --checkpoint data/detect/model/checkpoint.pt --max-frames 200 --out data/detect/score_valid_seen.json
    deps:
      - data/world/render
      - data/detect/model
      - stages/detect
    params:
      - detect
    outs:
      - data/detect/detections.parquet
    metrics:
      - data/detect/score_valid_seen.json:
          cache: false

  evaluate:
    # M-Track on the generated world's valid_unseen, oracle perception: the expert (its SR is the
    # replay success rate) and the perturbed agent under each tracker mode (the ablation table).
    foreach:
      - {agent: expert, tracker: none}
      - {agent: perturbed, tracker: none}
      - {agent: perturbed, tracker: passive}
      - {agent: perturbed, tracker: proactive}
      - {agent: perturbed, tracker: gt}
    do:
      cmd: mtrack evaluate --split valid_unseen --agent ${item.agent} --tracker ${item.tracker}
        --perception oracle --alfred data/generated --milestones data/tag/milestones.parquet --fresh
      deps:
        - data/generated
        - data/tag/milestones.parquet
        - stages/track
        - stages/agents
        - stages/evaluate
        - stages/world
        - mtrack_cli/evaluate.py
      params:
        - track
        - agents
        - evaluate
        - world
      outs:
        - data/evaluate/valid_unseen-${item.agent}-${item.tracker}-oracle

  imitation:
    # The learned agents' imitation data: the generated world's expert trajectories replayed, one row
    # per expert step (what the policy would see, what the expert did), built once for every agent.
    cmd: mtrack train-agent --agent lstm --data-only --alfred data/generated --data data/agents/imitation
    deps:
      - data/generated
      - stages/agents/learned
      - stages/world
    params:
      - train_agent.imitation
      - world
    outs:
      - data/agents/imitation

  train_agent:
    # LSTM-L and VLN-BERT-L, each trained without and with M-Track (imitation, then A2C), selected on
    # a fixed valid_seen sample.
    foreach:
      - {agent: lstm, tracking: "off"}
      - {agent: lstm, tracking: "on"}
      - {agent: vlnbert, tracking: "off"}
      - {agent: vlnbert, tracking: "on"}
    do:
      cmd: mtrack train-agent --agent ${item.agent} --tracking ${item.tracking} --alfred data/generated
        --data data/agents/imitation --out data/agents/${item.agent}-tracking-${item.tracking} --fresh
      deps:
        - data/agents/imitation
        - data/generated
        - stages/agents
        - stages/track
        - stages/evaluate
      params:
        - train_agent
        - world
        - track
      outs:
        - data/agents/${item.agent}-tracking-${item.tracking}/model.pt
        - data/agents/${item.agent}-tracking-${item.tracking}/model_imitation.pt
        - data/agents/${item.agent}-tracking-${item.tracking}/checkpoint.pt
        - data/agents/${item.agent}-tracking-${item.tracking}/curves.png
      metrics:
        - data/agents/${item.agent}-tracking-${item.tracking}/metrics.json:
            cache: false
      plots:
        - data/agents/${item.agent}-tracking-${item.tracking}/curves.csv:
            cache: false
            x: seconds
            y: valid_sr

  evaluate_learned:
    # The learned agents on 30 valid_unseen episodes, oracle perception: trained without tracking and
    # run without it, trained with tracking and run with proactive M-Track (the builder's milestones).
    foreach:
      - {agent: lstm, tracking: "off", tracker: none}
      - {agent: lstm, tracking: "on", tracker: proactive}
      - {agent: vlnbert, tracking: "off", tracker: none}
      - {agent: vlnbert, tracking: "on", tracker: proactive}
    do:
      cmd: mtrack evaluate --split valid_unseen --agent ${item.agent} --tracker ${item.tracker}
        --perception oracle --alfred data/generated --milestones data/tag/milestones.parquet
        --checkpoint data/agents/${item.agent}-tracking-${item.tracking} --sample 30 --fresh
      deps:
        - data/generated
        - data/tag/milestones.parquet
        - data/agents/${item.agent}-tracking-${item.tracking}/model.pt
        - stages/track
        - stages/agents
        - stages/evaluate
      params:
        - track
        - evaluate
        - world
      outs:
        - data/evaluate/valid_unseen-${item.agent}-${item.tracker}-oracle

  report:
    # The paper's tables from every run under data/evaluate (`make demo` then prints results and
    # errors); the generated world's plan tells the current subtask's objects from others.
    cmd: mtrack report results && mtrack report errors --plan data/generated/actions.parquet &&
      mtrack report ablation && mtrack report tasks
    deps:
      - data/evaluate
      - data/generated/actions.parquet
      - stages/report
      - mtrack_cli/report.py
    params:
      - report
    outs:
      - data/report/results.md
      - data/report/results.png
      - data/report/errors.md
      - data/report/errors.png
      - data/report/ablation.md
      - data/report/ablation.png
      - data/report/tasks.md
      - data/report/tasks.png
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

  report_html:
    # One offline page of every table, plot and episode (data/report/index.html), with animated
    # replays of a few episodes: a success of each of three runs and the first episode of each error kind.
    cmd: mtrack report html --plan data/generated/actions.parquet --videos demo
    deps:
      - data/evaluate
      - data/generated
      - data/tag/score_valid_seen.json
      - data/tag/score_valid_unseen.json
      - stages/report
      - stages/world
      - mtrack_cli/report.py
    params:
      - report
    outs:
      - data/report/index.html
      - data/report/plots
      - data/report/episodes

  report_builder:
    # The milestone builder's F1 beside the paper's (Table 2).
    cmd: mtrack report builder data/tag/score_valid_seen.json data/tag/score_valid_unseen.json
    deps:
      - data/tag/score_valid_seen.json
      - data/tag/score_valid_unseen.json
      - stages/report
      - mtrack_cli/report.py
    params:
      - report
    outs:
      - data/report/builder.md
      - data/report/builder.png
    plots:
      - data/report/builder.csv:
          cache: false
          x: target_type
          y: valid_unseen_ours
          template: bar_horizontal
