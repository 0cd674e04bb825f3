# No sections: every stage runs on its dataclass defaults (tests that must not read the repo's params.yaml).
