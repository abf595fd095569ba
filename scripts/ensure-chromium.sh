#!/usr/bin/env bash
# Make sure headless Chromium is available for the report's browser test
# (tests/eqcheck/report/test_browser.py).
#
# * chromium already on PATH (or at /usr/bin/chromium): prints its version, does nothing else.
# * missing and we are root with apt-get: `apt-get update` once, then
#   `apt-get install -y --no-install-recommends chromium` (Debian's package), and prints it.
# * missing and we cannot install it (not root, no apt-get, or the install failed): says so and
#   exits 0. The browser test then skips locally, and fails when CI=true, with the reason.
#
# Exit status: always 0 (this script never breaks `make verify` by itself).
set -u

say() { printf 'ensure-chromium: %s\n' "$*"; }

find_chromium() {
    for c in chromium chromium-browser; do
        if command -v "$c" >/dev/null 2>&1; then command -v "$c"; return 0; fi
    done
    if [ -x /usr/bin/chromium ]; then echo /usr/bin/chromium; return 0; fi
    return 1
}

if path="$(find_chromium)"; then
    say "found $path ($("$path" --version 2>/dev/null | head -n1 || echo 'version unknown'))"
    exit 0
fi

if [ "$(id -u)" != "0" ]; then
    say "chromium is not installed and this is not root, so it cannot be installed here."
    say "Install it yourself (Debian/Ubuntu: sudo apt-get install chromium); the browser test skips until then (fails when CI=true)."
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    say "chromium is not installed and apt-get is not available on this machine; install Chromium by hand."
    say "The browser test skips until then (fails when CI=true)."
    exit 0
fi

say "chromium missing: running apt-get update"
if ! DEBIAN_FRONTEND=noninteractive apt-get update -qq; then
    say "apt-get update failed (no access to the package mirror?); chromium not installed."
    exit 0
fi
say "installing Debian package chromium (apt-get install -y chromium)"
if ! DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/tmp/ensure-chromium.apt.log 2>&1; then
    say "apt-get install chromium failed; last lines of /tmp/ensure-chromium.apt.log:"
    tail -n 5 /tmp/ensure-chromium.apt.log | sed 's/^/    /'
    exit 0
fi

if path="$(find_chromium)"; then
    say "installed $path ($("$path" --version 2>/dev/null | head -n1 || echo 'version unknown'))"
else
    say "apt-get reported success but no chromium binary was found on PATH."
fi
exit 0
