#!/usr/bin/env bash
# One-time set-up on a fresh machine (Debian, Python 3.11, root): system library for
# open3d, then drake_dex with its pinned dependencies (CPU torch 2.13.0).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! ldconfig -p 2>/dev/null | grep -q libusb-1.0.so.0; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null
fi
python -m pip install -q --disable-pip-version-check -e ".[dev]"
