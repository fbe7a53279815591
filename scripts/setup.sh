#!/usr/bin/env bash
# Installs every build and run dependency from Debian 12's packages (needs root or sudo).
set -euo pipefail
PKGS=(cmake ninja-build g++ ccache pkg-config
      libeigen3-dev libtbb-dev doctest-dev nlohmann-json3-dev libcli11-dev
      libsqlite3-dev libpng-dev libcurl4-openssl-dev libcpp-httplib-dev libzip-dev
      libbullet-dev libembree-dev libosmesa6-dev liburdfdom-dev libutfcpp-dev
      libavcodec-dev libavformat-dev libavutil-dev libswscale-dev libgif-dev  # videos (ige render)
      libfreetype-dev fonts-dejavu-core  # the HUD's text
      python3 python3-dev python3-matplotlib python3-numpy python3-cloudpickle
      python3-typing-extensions pybind11-dev
      python3-torch  # only for examples/ppo_deepsea.py (PyTorch 1.13, CPU: 158 new packages, 571 MB
                     # installed, about 55 s here); the build and the rest of the tests do without
      libopenmpi-dev openmpi-bin  # optional (mpirun -np R ige ...); the build works without
      openssl)  # the CLI: the TLS test makes its own CA
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PKGS[@]} packages present"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "setup: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
