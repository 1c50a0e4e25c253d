#!/usr/bin/env bash
# Installs Debian's chromium for the browser tests (tests/test_html_report.py), if it is missing.
# Idempotent and quiet: does nothing when `chromium` is already on PATH. Run by `make test`.
# As root (as CI runs) it uses apt-get directly; otherwise sudo -n if that works without a password;
# otherwise it says what to run and exits 0 (the browser tests then skip, or fail under CI=true).
set -euo pipefail

if command -v chromium >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_browser.sh: no apt-get here; install Chromium and set QUASIVEL_CHROMIUM to its path" >&2
    exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
    SUDO=()
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    SUDO=(sudo -n)
else
    echo "install_browser.sh: chromium is missing; run as root: apt-get update && apt-get install -y chromium" >&2
    exit 0
fi
echo "install_browser.sh: installing Debian's chromium for the browser tests ..." >&2
export DEBIAN_FRONTEND=noninteractive
"${SUDO[@]}" apt-get update -qq >/dev/null
"${SUDO[@]}" apt-get install -y -qq chromium >/dev/null
command -v chromium >/dev/null
