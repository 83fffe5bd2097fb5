#!/usr/bin/env bash
# Tests of the QGIS plugin under a real QGIS (Debian's python3-qgis, headless).
#   1. installs python3-qgis + qgis-providers when missing (apt, ~1 GB, root),
#   2. makes .venv-qgis (QGIS's Python, system site packages, pytest + pytest-qgis),
#   3. runs qgis_plugin/tests with RAMPGIS_EXE = the repository's .venv/bin/rampgis.
# Usage: qgis_plugin/run_tests.sh [pytest args...]
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$REPO"

if ! dpkg-query -W -f='${Status}' python3-qgis 2>/dev/null | grep -q "install ok installed"; then
    SUDO=""
    if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
    if ! { $SUDO apt-get update && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y \
            --no-install-recommends python3-qgis qgis-providers; }; then
        echo "run_tests.sh: QGIS (python3-qgis) cannot be installed here: the plugin's tests" \
             "are SKIPPED" >&2
        exit 0
    fi
fi

VENV="$REPO/.venv-qgis"
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import pytest_qgis, qgis.core" \
        2>/dev/null; then
    /usr/bin/python3 -m venv --system-site-packages "$VENV"
    # no numpy from pip here: QGIS uses Debian's
    "$VENV/bin/python" -m pip install --quiet pytest pytest-qgis
fi

export RAMPGIS_EXE="${RAMPGIS_EXE:-$REPO/.venv/bin/rampgis}"
if [ ! -x "$RAMPGIS_EXE" ]; then
    echo "run_tests.sh: no rampgis executable at $RAMPGIS_EXE (make the .venv first)" >&2
    exit 2
fi
export QT_QPA_PLATFORM=offscreen
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/runtime-$(id -u)}"
mkdir -p -m 700 "$XDG_RUNTIME_DIR"
# pytest-qgis keeps a throwaway QGIS profile in qgis_plugin/.qgis-settings: remove it after
trap 'rm -rf "$REPO/qgis_plugin/.qgis-settings"' EXIT
"$VENV/bin/python" -m pytest -q -p no:cacheprovider qgis_plugin/tests "$@"
