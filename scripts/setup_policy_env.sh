#!/usr/bin/env bash
# Build one policy framework's own environment, .venv-<name>, next to the simulator's .venv:
#
#   bash scripts/setup_policy_env.sh openvla   # OpenVLA / OpenVLA-fractal / ReVLA: torch, transformers 4.40.1
#   bash scripts/setup_policy_env.sh rt1       # RT-1-X: tensorflow 2.15, tf-agents 0.19, tensorflow-hub 0.16
#   bash scripts/setup_policy_env.sh octo      # Octo 1.0 (octo-models/octo at 653c54a, cloned from GitHub)
#   bash scripts/setup_policy_env.sh rt1 --with-tests   # also pytest, for the tests that run inside it
#   bash scripts/setup_policy_env.sh openvla --with-ray # also Ray, for a GPU node of a Ray cluster (run --executor ray)
#
# The environment holds ood-bench's policies part (installed with --no-deps: no simulator, no pandas) with the
# `policies` extra of pyproject.toml, plus the framework at the versions its checkpoints need (the extra of
# the same name; for octo, octo's own pinned requirements.txt). Serve a policy from it and run the simulator
# from .venv:
#
#   .venv-openvla/bin/ood-bench serve --policy openvla --port 8765
#   .venv/bin/ood-bench run --policy remote://127.0.0.1:8765 --suite ood
#
# Environment variables: PYTHON (the interpreter to build from, default python3; Python 3.10 or 3.11, the
# versions TF 2.15 and octo 1.0 support), OOD_BENCH_JAX (octo only: the jax requirement; default
# jax[cuda12_pip]==0.4.20 where nvidia-smi runs, else jax[cpu]==0.4.20). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

usage="usage: bash scripts/setup_policy_env.sh openvla|rt1|octo [--with-tests] [--with-ray]"
name="${1:-}"
case "$name" in
  openvla | rt1 | octo) ;;
  *)
    echo "$usage" >&2
    exit 2
    ;;
esac
with_tests=""
with_ray=""
for flag in "${@:2}"; do
  case "$flag" in
    --with-tests) with_tests=1 ;;
    --with-ray) with_ray=1 ;;
    *)
      echo "$usage" >&2
      exit 2
      ;;
  esac
done

log() { printf '\n[setup %s] %s\n' "$name" "$*"; }

venv=".venv-$name"
python="${PYTHON:-python3}"
if ! "$python" -c 'import sys; sys.exit(not ((3, 10) <= sys.version_info[:2] <= (3, 11)))'; then
  echo "setup_policy_env.sh: $("$python" --version 2>&1) is not supported by the frameworks' pinned versions;" \
    "set PYTHON to a Python 3.10 or 3.11 interpreter" >&2
  exit 2
fi
if [ ! -x "$venv/bin/python" ]; then
  log "creating $venv"
  "$python" -m venv "$venv"
fi
pip=("$venv/bin/python" -m pip install -q)
"${pip[@]}" --upgrade "pip>=23" "setuptools>=68" wheel tomli

# Requirements of one extra, read from pyproject.toml (the one place they are written).
extra() {
  "$venv/bin/python" - "$1" <<'PY'
import sys
import tomli

with open("pyproject.toml", "rb") as f:
    print("\n".join(tomli.load(f)["project"]["optional-dependencies"][sys.argv[1]]))
PY
}

requirements="$(mktemp)"
trap 'rm -f "$requirements"' EXIT
extra policies > "$requirements"
if [ -n "$with_tests" ]; then
  echo pytest >> "$requirements"
fi
if [ -n "$with_ray" ]; then
  extra ray >> "$requirements"
fi

case "$name" in
  openvla | rt1)
    extra "$name" >> "$requirements"
    ;;
  octo)
    # octo's own setup.py installs no dependencies: install its pinned requirements.txt, then octo itself
    spec="$(extra octo | grep '^octo @')"
    url="${spec#octo @ git+}"
    commit="${url##*@}"
    url="${url%@*}"
    source_dir="$venv/src/octo"
    if [ ! -d "$source_dir/.git" ]; then
      log "cloning $url at $commit"
      git clone -q "$url" "$source_dir"
    fi
    git -C "$source_dir" checkout -q "$commit"
    if command -v nvidia-smi >/dev/null 2>&1; then
      jax="${OOD_BENCH_JAX:-jax[cuda12_pip]==0.4.20}"
    else
      jax="${OOD_BENCH_JAX:-jax[cpu]==0.4.20}"
    fi
    log "installing octo's requirements.txt and $jax"
    "${pip[@]}" -r "$source_dir/requirements.txt" "$jax" \
      -f https://storage.googleapis.com/jax-releases/jax_cuda_releases.html
    "${pip[@]}" --no-deps "$source_dir"
    ;;
esac

log "installing ood-bench's policies part and the framework"
"${pip[@]}" -r "$requirements"
"${pip[@]}" --no-deps -e .
# OpenVLA's vision backbone is timm's, and timm imports torchvision, whose compiled ops must match torch. A torch
# taken from a local CPU build (pip's find-links) beside PyPI's torchvision (a CUDA build) does not import; replace
# the pair by one that is built together (the same pair the CPU wheels of this architecture come in).
if [ "$name" = openvla ] && ! "$venv/bin/python" -c "import torchvision" >/dev/null 2>&1; then
  case "$(uname -m)" in
    aarch64) pair=("torch==2.9.1" "torchvision==0.24.1") ;;
    *) pair=("torch==2.14.1" "torchvision==0.29.1") ;;
  esac
  log "torchvision does not import beside this torch; installing ${pair[*]}, built together"
  "${pip[@]}" "${pair[@]}"
  "$venv/bin/python" -c "import timm, torchvision"
fi
"$venv/bin/python" -c "import ood_bench.policies"
log "done: serve with $venv/bin/ood-bench serve --policy NAME, run with .venv/bin/ood-bench run --policy remote://HOST:PORT"
