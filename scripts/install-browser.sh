#!/usr/bin/env bash
# Installs Debian's headless-capable Chromium for the browser tests (tests/test_browser*.py).
# Playwright for Python drives /usr/bin/chromium; we never run `playwright install` (it downloads
# its own browser builds from a CDN that these machines cannot reach).
# This script never fails the test run: without root or apt it warns and the browser tests skip.
set -u
if [ -x /usr/bin/chromium ]; then
    echo "install-browser: /usr/bin/chromium present"
    exit 0
fi
if [ "$(id -u)" != "0" ]; then
    echo "install-browser: WARNING: /usr/bin/chromium missing and not root; browser tests will skip" >&2
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install-browser: WARNING: no apt-get; browser tests will skip" >&2
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends chromium chromium-driver fonts-dejavu-core >/dev/null; then
    echo "install-browser: installed $(/usr/bin/chromium --version 2>/dev/null || echo chromium)"
else
    echo "install-browser: WARNING: apt-get could not install chromium; browser tests will skip" >&2
fi
exit 0
