#!/usr/bin/env bash
# System libraries that wheels need but do not ship. open3d 0.20 dlopens libusb-1.0 at import time.
# Idempotent: checks first, installs only what is missing (needs root + apt-get), else says what to do.
set -euo pipefail
missing=()
if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0\.so'; then
  missing+=(libusb-1.0-0)
fi
# the operator page's test (tests/planner/test_service.py) drives a real headless browser: Debian's own
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v chromedriver >/dev/null 2>&1 || missing+=(chromium-driver)
# pybullet's DIRECT mode and open3d's offscreen paths need nothing else; libgomp ships with torch.
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "[sysdeps] installing ${missing[*]} (open3d; the operator page's browser test)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "[sysdeps] missing system packages: ${missing[*]} (open3d needs libusb-1.0 to import; the page test, chromium)." >&2
  echo "[sysdeps] install them as root, e.g.: sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
