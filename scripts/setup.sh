#!/usr/bin/env bash
# Installs what the build needs beyond the Rust toolchain, only where it is missing:
# - cmake and libclang (HiGHS, the MILP solver of `--method exact`, builds from source);
# - libtorch: PyTorch 2.11.0 from PyPI, CPU-minimal, in the project's .venv (tch 0.24 is
#   built against it; .cargo/config.toml points LIBTORCH there).
set -euo pipefail
cd "$(dirname "$0")/.."

TORCH=2.11.0
if [[ ! -f .venv/lib/python3.11/site-packages/torch/lib/libtorch_cpu.so ]]; then
  echo "setup: installing torch $TORCH (CPU-minimal) into .venv" >&2
  python3.11 -m venv .venv 2>/dev/null || python3 -m venv .venv
  # libtorch_cpu needs only the CUDA runtime and CUPTI libraries, not the rest of CUDA.
  .venv/bin/pip install -q --disable-pip-version-check --no-deps \
    "torch==$TORCH" nvidia-cuda-runtime==13.0.96 nvidia-cuda-cupti==13.0.85
fi

need=()
command -v cmake >/dev/null 2>&1 || need+=(cmake)
if ! ldconfig -p 2>/dev/null | grep -q 'libclang\(-[0-9.]*\)\?\.so'; then
  need+=(libclang1-14)
fi
if ((${#need[@]})); then
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "setup: please install ${need[*]} (cmake and libclang) with your package manager" >&2
    exit 1
  fi
  sudo=""
  [[ $(id -u) -eq 0 ]] || sudo="sudo"
  echo "setup: installing ${need[*]}" >&2
  $sudo apt-get update -qq
  # libclang1-14, not libclang-dev: the -dev package would upgrade libc6.
  $sudo apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
