#!/usr/bin/env bash
# The GPU checks of the benchmark suite (benchmarks/gpu.py), under 10 minutes on one H100.
# Works offline on a bare machine holding only a copy of the repo: it installs nothing and uses
# the first Python it finds that imports torch ($PYTHON, ./.venv, python3, python); each check
# that lacks a package (open_clip, mujoco, the project's deps) is skipped with the reason.
# Results: $OUT/gpu.json when OUT is set, else benchmarks/results/gpu.json.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
OUT_DIR="${OUT:-benchmarks/results}"
export MUJOCO_GL="${MUJOCO_GL:-egl}" HF_HUB_OFFLINE=1 WANDB_MODE=offline PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"

PY=""
for candidate in "${PYTHON:-}" .venv/bin/python python3 python; do
    [[ -n "$candidate" ]] && command -v "$candidate" >/dev/null 2>&1 || continue
    if "$candidate" -c "import torch" >/dev/null 2>&1; then PY="$candidate"; break; fi
done
mkdir -p "$OUT_DIR"
if [[ -z "$PY" ]]; then
    msg="no Python with torch found (tried \$PYTHON, .venv/bin/python, python3, python): nothing measured"
    echo "[gpu] SKIPPED: $msg" >&2
    printf '{"skipped": "%s"}\n' "$msg" > "$OUT_DIR/gpu.json"
    exit 0
fi
echo "[gpu] python: $PY ($("$PY" -c 'import torch; print("torch", torch.__version__, "cuda", torch.cuda.is_available())'))"
for pkg in open_clip mujoco gymnasium_robotics hydra stable_baselines3; do
    "$PY" -c "import $pkg" >/dev/null 2>&1 || echo "[gpu] note: $pkg is missing: the checks that need it are skipped"
done
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
timeout 570 "$PY" benchmarks/gpu.py "$OUT_DIR"
