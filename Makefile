# cospeech_ros: every target sets up the stack it needs first (idempotent, seconds when ready):
# the demos the runtime and the simulated arm, training and evaluation PyTorch too, tests all.
SHELL := /bin/bash
RUN := scripts/env.sh

.PHONY: setup setup-sim setup-training test lint demo demo-speech model eval bench clean help
help:
	@echo "make setup   install everything (venv, ROS wheels or your ROS install, apt packages) and colcon build"
	@echo "             (a robot needs only the runtime: scripts/setup.sh runtime; README, Install)"
	@echo "make test    all tests, lint included (what CI runs)"
	@echo "make demo    the main job on the bundled default"
	@echo "make demo-speech  text -> the robot's speech (WAV) and its gestures, in sync, with the offsets"
	@echo "make lint    ruff + xmllint only"
	@echo "make model   rebuild the shipped models from scratch (CPU: 2 h 16 min measured on 2 AVX2 cores)"
	@echo "make eval    the paper's evaluation of those models -> docs/evaluation.md"
	@echo "make bench   latency, quality vs lookahead, RTF, footprint, training speed -> docs/performance.md"

setup:
	@scripts/setup.sh test

setup-sim:
	@scripts/setup.sh sim

setup-training:
	@scripts/setup.sh training

lint: setup
	@$(RUN) scripts/lint.sh

test: setup
	@$(RUN) scripts/lint.sh
	@$(RUN) python -m pytest

demo: setup-sim
	@$(RUN) cospeech-demo $(if $(MODEL),--model $(MODEL))

demo-speech: setup-sim
	@$(RUN) cospeech-say

model: setup-training
	@$(RUN) scripts/make_model.sh
	@scripts/setup.sh training

eval: setup-training
	@$(RUN) scripts/make_eval.sh

bench: setup
	@$(RUN) scripts/make_bench.sh

clean:
	rm -rf build install log out
