# Every hyperparameter of the pipeline, one section per stage. Each section is loaded into the
# stage's typed dataclass (stages/<stage>/params.py); CLI flags override it for ad-hoc runs.
# Precedence: dataclass defaults < this file < CLI flags.

prepare:
  # What to do with an annotation that has fewer step sentences than the plan has subgoals
  # (27 of ALFRED's 21,689 annotations do): "error" stops, "warn" keeps it and reports it.
  short_annotations: warn
  skip_invalid: false
