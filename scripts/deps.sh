#!/usr/bin/env bash
# The one list of Debian 12 packages tofgate needs, installed idempotently.
# Used by `make run`, `make test`, `make bench` and `make package`.
# Quiet when everything is already installed; needs root (or sudo) otherwise.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache
  qtbase5-dev libqt5charts5-dev libqt5svg5-dev libqt5opengl5-dev
  libvtk9-dev libvtk9-qt-dev
  libpcl-dev libeigen3-dev libboost-dev
  libusb-1.0-0-dev libopenigtlink-dev libsuitesparse-dev
  libpng-dev  # compact recordings: 16-bit depth and amplitude PNGs
  nlohmann-json3-dev  # JSON parsing and writing (core/src/json.cpp), header-only
  libcli11-dev  # tofgate-cli's command line (app/cli), header-only
  libgtest-dev libgmock-dev libbenchmark-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-calib3d-dev
  libdcmtk-dev  # DICOM RT structure sets and plans (core/planning, dcmdata)
  libopenblas0-serial  # the BLAS under CHOLMOD (registration): optimised, one thread; the reference BLAS is 2.6x slower
  xvfb xauth libgl1-mesa-dri
  locales
  clang-14 libclang-rt-14-dev  # libFuzzer targets (make fuzz; make test: fixed runs per target)
  clang-format-14  # the code style check of make test (scripts/check_format.sh, .clang-format)
  file  # CPack DEB: the ELF files for dpkg-shlibdeps and the -dbgsym split
  git  # the commit in --version and the About box
  lintian  # make package / the package test: the .deb has no lintian error
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "scripts/deps.sh: missing packages: ${missing[*]}" >&2
    echo "scripts/deps.sh: run as root (or install sudo) to install them" >&2
    exit 1
  fi
fi

echo "scripts/deps.sh: installing ${#missing[@]} Debian packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/tmp/tofgate-apt.log 2>&1 || {
  echo "scripts/deps.sh: apt-get install failed; last lines of /tmp/tofgate-apt.log:" >&2
  tail -n 30 /tmp/tofgate-apt.log >&2
  exit 1
}
echo "scripts/deps.sh: done"
