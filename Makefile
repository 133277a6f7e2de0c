# vlmrm_exp: `make help` lists the targets. Every target sets up what it needs itself.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1
export WANDB_MODE ?= offline

.DEFAULT_GOAL := help
.PHONY: help install system-deps demo ablation baselines figures phase-diagram test test-slow test-full mutation test-integration test-slurm slurm-up slurm-down vllm-cpu vllm-serve vllm-serve-tiny bench bench-gpu bench-gpu-dry docs lint format clean

help: ## show this help
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  \033[36m%-18s\033[0m %s\n", $$1, $$2}'

system-deps: ## Debian packages for headless MuJoCo rendering (EGL/OSMesa)
	@bash scripts/install_system_deps.sh

$(VENV)/.installed: pyproject.toml
	@bash scripts/install_system_deps.sh
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -U pip setuptools wheel
	$(PY) -m pip install -q -e '.[dev]'
	@touch $@

install: $(VENV)/.installed ## create .venv and install the project with its test tools

demo: install ## the main job: FetchReach + depth_blind reward, front camera, SAC (~2 min on 2 idle CPU cores)
	$(PY) -m vlmrm_exp

ABLATION_DIR ?= outputs/multirun/camera_ablation_cpu
ablation: install ## the camera ablation at CPU scale: the study's 45-degree camera, front, and split, 3 seeds (~30-45 min), then its table
	$(PY) -m vlmrm_exp --multirun camera=study45,front,split seed=0,1,2 hydra.sweep.dir=$(ABLATION_DIR)
	$(PY) -m vlmrm_exp task=report task.multirun_dir=$(ABLATION_DIR) hydra.run.dir=$(ABLATION_DIR)/report

BASELINES_DIR ?= outputs/multirun/baselines
baselines: install ## every env solved with its own reward (FetchReach: the study's DDPG+HER), 3 seeds (~1.5 h on 2 cores), then its success table with steps to success
	$(PY) -m vlmrm_exp --multirun experiment=baselines task.progress_bar=false hydra.sweep.dir=$(BASELINES_DIR)/envs
	$(PY) -m vlmrm_exp --multirun experiment=study env=fetch_reach rm=ground_truth seed=0,1,2 task.progress_bar=false task.video.n_episodes=0 hydra.sweep.dir=$(BASELINES_DIR)/fetch_reach
	$(PY) -m vlmrm_exp task=success_table 'task.multirun_dir=[$(BASELINES_DIR)/envs,$(BASELINES_DIR)/fetch_reach]' hydra.run.dir=$(BASELINES_DIR)/table

FIGURES_DIR ?= outputs/figures
FIGURES_ARGS ?=
figures: install ## every CPU-reproducible figure of the study into $(FIGURES_DIR) with index.md (~15-25 min, small step counts)
	$(PY) -m vlmrm_exp.analysis.make_figures --out $(FIGURES_DIR) $(FIGURES_ARGS)

PHASE_DIR ?= outputs/phase_diagram
PHASE_ARGS ?=
phase-diagram: install ## success and corridor share over rm=surrogate's depth sensitivity x lateral noise, study45 and split, 3 seeds (~4.5 h of CPU; PHASE_ARGS=--quick: a smoke test, ~40 s of CPU)
	$(PY) -m vlmrm_exp.analysis.phase_diagram --out $(PHASE_DIR) $(PHASE_ARGS)

# pytest-xdist workers: one per core of the 2-core machines the suite's time is measured on
TEST_WORKERS ?= 2
test: install ## the fast suite (~4.5 min on 2 cores, two pytest-xdist workers): unit tests, the composition draw, one end-to-end run per concept
	$(PY) -m pytest -q -n $(TEST_WORKERS)

test-slow: install ## the slow tier CI runs too: subprocess, multirun, pip-install and long-resume tests, a larger draw
	VLMRM_COMPOSITIONS=40 $(PY) -m pytest -q -n $(TEST_WORKERS) -m "slow and not integration and not slurm"

test-full: install ## every test but the vLLM-server ones, slow ones included (make test-integration runs those)
	VLMRM_COMPOSITIONS=60 $(PY) -m pytest -q -m "not integration and not slurm"

$(VENV)/.installed-mutation: $(VENV)/.installed
	$(PY) -m pip install -q -e '.[mutation]'
	@touch $@

MUTATION_ARGS ?=
mutation: $(VENV)/.installed-mutation ## mutmut over the trust-critical modules, each against its own tests, then a kill-rate table (3-8 min a module on 2 cores, the resume-tested ones longer; MUTATION_ARGS="wrappers gt_mix")
	$(PY) scripts/mutation.py $(MUTATION_ARGS)

vllm-cpu: ## the CPU vLLM server's own venv (.venv-vllm, ~3.5 GB, 2-5 min; a rerun takes under a second)
	@bash scripts/setup_vllm_cpu.sh

VLLM_ARGS ?= rm=qwen25vl env=cartpole
vllm-serve: install ## serve a run's VLM by hand: make vllm-serve VLLM_ARGS="rm=gemma3 env=fetch_reach"
	$(PY) -m vlmrm_exp.rewards.vlm.server $(VLLM_ARGS)

vllm-serve-tiny: install vllm-cpu ## serve the tiny random Qwen2-VL on CPU at 127.0.0.1:8000 (Ctrl-C stops it)
	$(PY) -m vlmrm_exp.rewards.vlm.server rm=vlm_tiny rm.tiny=qwen2_vl env=cartpole

test-integration: install vllm-cpu ## tests against a real CPU vLLM server (~3-4 min, ~4 GB RAM)
	$(PY) -m pytest -q -m integration

# The one-node SLURM cluster of scripts/slurm_local.sh (needs root: Debian packages, daemons).
SLURM_DIR ?= /tmp/vlmrm-slurm
slurm-up: ## start a real one-node SLURM cluster on this machine (installs slurm + munge if missing)
	@VLMRM_SLURM_DIR=$(SLURM_DIR) bash scripts/slurm_local.sh start

slurm-down: ## stop that cluster (only the daemons it started)
	@VLMRM_SLURM_DIR=$(SLURM_DIR) bash scripts/slurm_local.sh stop

test-slurm: install ## sweeps, time-limit signal, requeue and scancel on a real SLURM cluster it starts and stops (~3 min)
	@VLMRM_SLURM_DIR=$(SLURM_DIR) bash scripts/slurm_local.sh start
	@SLURM_CONF=$(SLURM_DIR)/slurm.conf VLMRM_REQUIRE_SLURM=1 $(PY) -m pytest -q -m slurm; rc=$$?; \
		VLMRM_SLURM_DIR=$(SLURM_DIR) bash scripts/slurm_local.sh stop; exit $$rc

BENCH_ARGS ?= --quick --threads 1
bench: install ## benchmark suite of measured ratios -> benchmarks/results/*.json + latest.md (BENCH_ARGS="--quick --threads 1")
	$(PY) -m benchmarks $(BENCH_ARGS)

bench-gpu: ## GPU checks, one H100, < 10 min: ViT-H-14 bf16 raw and in the pipeline, EGL FetchReach at 16-128 envs, vLLM on a Gemma-3-27B-sized dummy; task=plan's estimates beside
	bash benchmarks/gpu.sh

bench-gpu-dry: ## the GPU checks at tiny dims on this CPU (~4 min; the vLLM one needs make vllm-cpu): a GPU run then fails on nothing but the GPU
	GPU_DRY_RUN=1 PYTHON=$(PY) bash benchmarks/gpu.sh

docs: install ## rewrite the generated parts of docs/ (configuration.md from conf/ and the schemas, performance.md from benchmarks/results/latest.md)
	$(PY) scripts/gen_docs.py

lint: install ## ruff check and ruff format --check
	$(VENV)/bin/ruff check vlmrm_exp tests benchmarks scripts
	$(VENV)/bin/ruff format --check vlmrm_exp tests benchmarks scripts

format: install ## ruff format
	$(VENV)/bin/ruff format vlmrm_exp tests benchmarks scripts

clean: ## caches and build leftovers (keeps .venv and outputs/)
	rm -rf .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
