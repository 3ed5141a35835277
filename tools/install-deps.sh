#!/usr/bin/env bash
# Installs every Debian package swept needs to build, test and run (Debian 12 bookworm).
# Idempotent: a second run only checks what is there, and says nothing unless it installs.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev liburdfdom-dev libassimp-dev libqhull-dev
  libfcl-dev libccd-dev liboctomap-dev
  libtbb-dev libdnnl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libspdlog-dev libnanoflann-dev libstb-dev
  libvulkan-dev mesa-vulkan-drivers vulkan-tools glslang-tools spirv-tools
  cyclonedds-dev cyclonedds-tools
  python3-torch python3-numpy python3-matplotlib libopenblas0-pthread
  python3-dev pybind11-dev python3-pybind11 python3-pytest
  openssl iproute2 util-linux
)

missing=()
for p in "${packages[@]}"; do
  # dpkg-query prints "install ok installed" for a package that is fully there.
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps: installing ${#missing[@]} package(s): ${missing[*]}"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
# Refresh the package lists only when they are absent or older than a day.
lists=/var/lib/apt/lists
if [ -z "$(find "$lists" -maxdepth 1 -name '*_Packages' -mtime -1 2>/dev/null | head -1)" ]; then
  $sudo apt-get update -qq
fi
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
