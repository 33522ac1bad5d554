# cospeech_ros: every target bootstraps through `setup` (idempotent, seconds when ready).
SHELL := /bin/bash
RUN := scripts/env.sh

.PHONY: setup test lint demo demo-speech model eval bench clean help
help:
	@echo "make setup   install everything (venv, ROS wheels or your ROS install, apt packages) and colcon build"
	@echo "make test    all tests, lint included (what CI runs)"
	@echo "make demo    the main job on the bundled default"
	@echo "make demo-speech  text -> the robot's speech (WAV) and its gestures, in sync, with the offsets"
	@echo "make lint    ruff + xmllint only"
	@echo "make model   rebuild the shipped models from scratch (CPU: 1 h 47 min measured on 2 AVX2 cores)"
	@echo "make eval    the paper's evaluation of those models -> docs/evaluation.md"
	@echo "make bench   latency, quality vs lookahead, RTF, footprint, training speed -> docs/performance.md"

setup:
	@scripts/setup.sh

lint: setup
	@$(RUN) scripts/lint.sh

test: setup
	@$(RUN) scripts/lint.sh
	@$(RUN) python -m pytest cospeech_ros/test bench/test

demo: setup
	@$(RUN) cospeech-demo $(if $(MODEL),--model $(MODEL))

demo-speech: setup
	@$(RUN) cospeech-say

model: setup
	@$(RUN) scripts/make_model.sh
	@scripts/setup.sh

eval: setup
	@$(RUN) scripts/make_eval.sh

bench: setup
	@$(RUN) scripts/make_bench.sh

clean:
	rm -rf build install log out
