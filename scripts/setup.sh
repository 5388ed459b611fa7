#!/usr/bin/env bash
# Set up ood-bench on a fresh Debian machine (or any machine with Python >= 3.10 and a Vulkan driver):
#   - the Vulkan CPU driver (Mesa lavapipe >= 24.3) when running as root on Debian without a GPU driver,
#   - Chromium (headless: the report's browser test and `ood-bench report --screenshot`), as root on Debian,
#   - a virtual environment in .venv with the CPU build of torch and ood-bench (editable, with test extras and Ray),
#   - the assets: downloaded from upstream GitHub, or copied from a local mirror when
#     $OOD_BENCH_ASSET_MIRROR is set, then prepared.
# Safe to run again: each step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '\n[setup] %s\n' "$*"; }

install_vulkan_driver() {
  if ! command -v apt-get >/dev/null 2>&1 || [ "$(id -u)" != 0 ]; then
    log "not root or no apt-get: make sure a Vulkan driver is installed (Mesa >= 24.3 lavapipe, or a GPU driver)"
    return
  fi
  local version codename
  version=$(cut -d. -f1 /etc/debian_version 2>/dev/null || echo 0)
  if dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | grep -Eq '^(2[5-9]|24\.[3-9])'; then
    log "Mesa Vulkan driver already installed"
    return
  fi
  if [ "$version" = 12 ]; then
    codename=bookworm
    if ! grep -rqs "${codename}-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
      log "adding ${codename}-backports (Mesa >= 24.3 for SAPIEN's CPU renderer)"
      printf 'Types: deb\nURIs: http://deb.debian.org/debian\nSuites: %s-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
        "$codename" > /etc/apt/sources.list.d/ood-bench-backports.sources
    fi
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q -t "${codename}-backports" mesa-vulkan-drivers libvulkan1
  else
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q mesa-vulkan-drivers libvulkan1
  fi
}

install_browser() {
  if command -v chromium >/dev/null 2>&1; then
    log "Chromium already installed"
    return
  fi
  if ! command -v apt-get >/dev/null 2>&1 || [ "$(id -u)" != 0 ]; then
    log "not root or no apt-get: install Chromium for the report's browser test (Debian: apt-get install chromium)"
    return
  fi
  log "installing Chromium (the report's browser test runs it headless)"
  apt-get update -q
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends chromium fonts-dejavu-core
}

install_python_packages() {
  if [ ! -x .venv/bin/python ]; then
    log "creating .venv"
    python3 -m venv .venv
  fi
  # the CPU build of torch first (mani-skill needs torch; an unpinned install would pull a multi-GB CUDA build)
  if ! .venv/bin/python -c "import torch" >/dev/null 2>&1; then
    log "installing torch (CPU)"
    .venv/bin/pip install -q "torch==2.13.0" || .venv/bin/pip install -q torch --index-url https://download.pytorch.org/whl/cpu
  fi
  log "installing ood-bench, its test extras (the docs tools among them) and Ray (the Ray executor's tests)"
  .venv/bin/pip install -q -e ".[dev,ray]"
}

fetch_assets() {
  if [ -n "${OOD_BENCH_ASSET_MIRROR:-}" ]; then
    log "assets: copying from the mirror $OOD_BENCH_ASSET_MIRROR"
  else
    log "assets: downloading from upstream GitHub (set OOD_BENCH_ASSET_MIRROR to copy from a local mirror)"
  fi
  .venv/bin/ood-bench assets fetch
  .venv/bin/ood-bench assets prepare
}

install_vulkan_driver
install_browser
install_python_packages
fetch_assets
log "done: .venv/bin/ood-bench is ready"
