#!/usr/bin/env bash
# Install Debian's OpenFOAM (only needed to regenerate data/ with scripts/openfoam_wake.py;
# neither the tests nor CI need it).
set -euo pipefail
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq openfoam
echo "OpenFOAM installed: source /usr/share/openfoam/etc/bashrc"
