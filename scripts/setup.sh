#!/usr/bin/env bash
# Installs what the build needs beyond the Rust toolchain, only where it is missing:
# cmake and libclang (HiGHS, the MILP solver of `--method exact`, builds from source).
set -euo pipefail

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
