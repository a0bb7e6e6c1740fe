#!/usr/bin/env bash
# Installs the system packages the project needs (compilers, User-mode Linux for the vcan VM,
# QEMU and a kernel image for the VM where UML cannot run, can-utils, Chromium for the
# headless check of the campaign report). Called by the Makefile when something is missing; safe to re-run.
# Only Debian packages: nothing is downloaded from anywhere else.
set -euo pipefail

PACKAGES=(
  build-essential git
  python3 python3-venv
  gcc-arm-none-eabi libnewlib-arm-none-eabi binutils-arm-none-eabi
  qemu-system-arm
  user-mode-linux
  qemu-system-x86 linux-image-amd64 busybox-static
  qemu-user
  can-utils iproute2 kmod
  clang libclang-rt-14-dev
  chromium fonts-dejavu-core
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "error: missing system packages: ${missing[*]}" >&2
  echo "run: sudo apt-get update && sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
echo "installing system packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
# another apt run on the machine (unattended upgrades, a second checkout's setup) holds the
# lock for a while: wait for it instead of failing
apt-get -o DPkg::Lock::Timeout=600 update -qq
apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
