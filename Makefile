# mtrack: `make demo` sets everything up and runs the pipeline on the embedded (generated) world;
# `make test` sets up and runs the test suite. Both are idempotent on a fresh Debian machine.

PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
NLTK    := $(CURDIR)/.nltk_data
STAMP   := $(VENV)/.mtrack-installed
export NLTK_DATA := $(NLTK)
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
export PATH := $(CURDIR)/$(BIN):$(PATH)

.PHONY: setup demo alfred test bench lint clean-data wordnet chromium

setup: $(STAMP) $(NLTK)/corpora/wordnet/lexnames

$(BIN)/python:
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev,ray]'
	touch $(STAMP)

# WordNet 3.0 from Debian's packages, copied into the project's own nltk_data directory.
$(NLTK)/corpora/wordnet/lexnames: | $(STAMP)
	@if [ ! -f /usr/share/wordnet/data.noun ] || [ ! -f /usr/share/wordnet/index.sense ]; then \
	  if command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's wordnet-base and wordnet-sense-index"; \
	    (apt-get install -y -q wordnet-base wordnet-sense-index >/dev/null 2>&1 || \
	     (apt-get update -q >/dev/null && apt-get install -y -q wordnet-base wordnet-sense-index >/dev/null)) || \
	     { echo "error: could not install wordnet-base/wordnet-sense-index with apt-get (run as root?)"; exit 1; }; \
	  else \
	    echo "error: apt-get is not available: install WordNet 3.0 (Debian packages wordnet-base and wordnet-sense-index) by hand"; exit 1; \
	  fi; \
	fi
	$(BIN)/python -m stages.wordnet $(NLTK)

# The embedded default end to end: generate -> tag -> evaluate -> report, render -> detect (the
# detector's scores), and the learned agents (imitation data -> train_agent -> evaluate_learned).
# `dvc repro prepare` reads the real ALFRED copy; it is not in the demo.
demo: setup chromium
	$(BIN)/dvc repro evaluate_learned report report_html detect
	@cat data/report/results.md data/report/errors.md
	@$(BIN)/python -c "import json; d = json.load(open('data/detect/score_valid_seen.json')); \
	  print('detector on generated valid_seen: mask AP@0.5 %.3f, box AP@0.5 %.3f, reachability accuracy %.3f' \
	  % (d['mask_ap50'], d['box_ap50'], d['reachable']['accuracy']))"
	@$(BIN)/python -m stages.agents.learned.summary data/evaluate
	@echo "report page: $(CURDIR)/data/report/index.html"

# The ALFRED pipeline (pipelines/alfred: the same stage definitions, its own params.yaml and
# pipeline.yaml): the whole CPU recipe on a real ALFRED copy, $$MTRACK_ALFRED or ../shared/alfred,
# linked as pipelines/alfred/alfred. Hours on 2 cores; `dvc repro` resumes and reruns what changed.
ALFRED_COPY := $(abspath $(or $(MTRACK_ALFRED),$(CURDIR)/../shared/alfred))
alfred: setup chromium
	@test -d "$(ALFRED_COPY)/json_2.1.0" || { echo "error: no ALFRED copy at $(ALFRED_COPY) (json_2.1.0/ missing; set MTRACK_ALFRED)"; exit 1; }
	ln -sfn "$(ALFRED_COPY)" pipelines/alfred/alfred
	$(BIN)/dvc repro pipelines/alfred/dvc.yaml
	@cat pipelines/alfred/data/report/results.md pipelines/alfred/data/report/ablation.md

test: setup chromium
	MTRACK_PROGRESS=0 $(BIN)/python -m pytest -q -n 2 --dist loadgroup --durations=15

# Every benchmark runs; a script exits non-zero when its figure misses its bar, and the list of
# those is printed at the end (make bench then fails).
bench: setup
	@failed=""; for f in bench/bench_*.py; do echo "== $$f"; MTRACK_PROGRESS=0 $(BIN)/python $$f || failed="$$failed $$f"; done; \
	if [ -n "$$failed" ]; then echo "below their bars:$$failed"; exit 1; fi

# Chromium from Debian's packages: the report page's test opens it headless (it skips without one).
chromium:
	@if ! command -v chromium >/dev/null 2>&1; then \
	  if command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's chromium"; \
	    (apt-get install -y -q chromium >/dev/null 2>&1 || \
	     (apt-get update -q >/dev/null && apt-get install -y -q chromium >/dev/null)) || \
	     echo "warning: could not install chromium with apt-get (run as root?): the page test will skip"; \
	  else \
	    echo "warning: apt-get is not available: install Chromium by hand, or the page test skips"; \
	  fi; \
	fi

lint: setup
	$(BIN)/ruff check mtrack_cli stages tests bench

clean-data:
	rm -rf data/prepare data/generated data/world data/tag data/detect data/evaluate data/report
