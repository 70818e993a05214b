#!/usr/bin/env bash
# Installs Debian 12's libopen3d-dev (Open3D 0.16), the benchmark peer's library, when missing.
# Only apps/bench/open3d_fusion_peer links it (-DVANTAGE_WITH_OPEN3D=ON).
set -euo pipefail
status="$(dpkg-query -W -f='${Status}' libopen3d-dev 2>/dev/null || true)"
if [ "$status" = "install ok installed" ]; then exit 0; fi
echo "install-open3d: installing libopen3d-dev (the Open3D 0.16 peer)"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
  libopen3d-dev
