#!/usr/bin/env bash
# Set up hfcosim in ./.venv: a virtual environment with the package and its
# dependencies from PyPI (pass --test to add the test tools).  Needs Python >= 3.10
# and a C compiler (the FMUs are compiled from fmus/ on first use).
set -euo pipefail
cd "$(dirname "$0")/.."

extras=""
[ "${1:-}" = "--test" ] && extras="[test]"

PY="${PYTHON:-python3}"
if ! "$PY" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2>/dev/null; then
    echo "setup: need Python >= 3.10 as '$PY' (set PYTHON=/path/to/python3.11)" >&2
    exit 2
fi
if ! command -v "${CC:-cc}" >/dev/null 2>&1 && ! command -v gcc >/dev/null 2>&1 \
        && ! command -v clang >/dev/null 2>&1; then
    echo "setup: no C compiler found: install one (Debian/Ubuntu: apt-get install gcc)" >&2
    exit 2
fi
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet ".${extras}"
.venv/bin/hfcosim fmus build >/dev/null
if [ "${1:-}" = "--test" ]; then
    # the SocketCAN tests boot a small VM (tests/test_socketcan_vm.py): install what it
    # needs from Debian's packages when missing (apt-get, as root or with sudo -n) and build
    # its image into ~/.cache/hfcosim/vm (nothing to do when it is up to date); without
    # apt-get or the packages the setup goes on and those tests skip with the reason
    if ! vm_log="$(bash scripts/vm/build.sh --install 2>&1)"; then
        echo "setup: the VM for the SocketCAN tests was not built ($(printf '%s\n' "$vm_log" | tail -1));" \
             "those tests will skip" >&2
    fi
fi
echo "setup: hfcosim installed in .venv ($(.venv/bin/python --version))" >&2
