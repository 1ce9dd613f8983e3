#!/usr/bin/env bash
# One entry point for set-up and the two README commands:
#   ./do demo   render the embedded default dataset to demo.png
#   ./do test   run the whole test suite (lint included)
# On a fresh Debian machine, run as root, it installs the system packages it needs (Python,
# venv, Mesa's EGL/llvmpipe driver), creates .venv in the checkout and installs mspp into it.
set -euo pipefail
cd "$(dirname "$0")"

# xvfb and the GLX / X libraries glfw loads: the viewer tests run `mspp view` under Xvfb.
# chromium: the `mspp serve` tests load its page in headless Chromium.
PKGS=(python3 python3-venv python3-pip libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libgbm1
      xvfb xauth libglx-mesa0 libxrandr2 libxinerama1 libxcursor1 libxi6 libxxf86vm1
      chromium)

system_packages() {
    local missing=()
    for p in "${PKGS[@]}"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" \
            || missing+=("$p")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    if [ "$(id -u)" -ne 0 ]; then
        echo "do: missing system packages: ${missing[*]} (run as root, or apt-get install them)" >&2
        exit 1
    fi
    echo "do: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

venv() {
    if command -v dpkg-query >/dev/null; then system_packages; fi
    if [ ! -x .venv/bin/python ]; then
        python3 -m venv .venv
    fi
    # Re-install only when the project's metadata changed.
    local stamp=.venv/.mspp-installed want
    want=$(sha256sum pyproject.toml | cut -d' ' -f1)
    if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        .venv/bin/python -m pip install -q --upgrade pip
        .venv/bin/python -m pip install -q -e ".[test]"
        echo "$want" > "$stamp"
    fi
}

case "${1:-}" in
    demo)
        venv
        .venv/bin/mspp demo -o demo.png "${@:2}"
        ;;
    test)
        venv
        .venv/bin/ruff check src tests tools
        .venv/bin/ruff format --check src tests tools
        .venv/bin/python -m pytest "${@:2}"
        ;;
    setup)
        venv
        ;;
    *)
        echo "usage: ./do demo [mspp demo options] | ./do test [pytest options] | ./do setup" >&2
        exit 2
        ;;
esac
