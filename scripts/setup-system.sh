#!/usr/bin/env bash
# Installs the Debian packages the firmware build, the emulated board and the browser tests
# need. Does nothing when they are all present; needs root (or sudo) otherwise.
set -euo pipefail

packages=(
    gcc-avr avr-libc binutils-avr arduino-core-avr   # firmware build
    simavr libsimavr-dev libsimavrparts1             # emulated ATmega2560
    chromium                                         # browser tests of the meshcat viewer
    liburdfdom-tools                                 # check_urdf
    g++ make
)

missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "setup-system: installing ${missing[*]}"
sudo=""
[ "$(id -u)" -ne 0 ] && sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q "${missing[@]}"
