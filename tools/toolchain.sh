#!/usr/bin/env bash
# toolchain.sh - make sure the Debian packages the board builds need are here.
#
#   tools/toolchain.sh arm      gcc-arm-none-eabi + newlib (+ libstdc++ for the rp2 port), cmake
#   tools/toolchain.sh qemu     qemu-system-arm
#   tools/toolchain.sh node     Node.js and npm (rp2040js)
#
# Missing packages are installed with apt-get when this runs as root (CI does); otherwise it
# stops with one line naming the command to run. Exit 0 when everything is present.
set -euo pipefail

pkgs=()
need() {   # need COMMAND-OR-FILE PACKAGE...
  local probe=$1; shift
  if [[ $probe == /* ]]; then [[ -e $probe ]] && return 0; else command -v "$probe" >/dev/null 2>&1 && return 0; fi
  pkgs+=("$@")
}

for what in "$@"; do
  case $what in
    arm)  need arm-none-eabi-gcc gcc-arm-none-eabi
          need /usr/lib/arm-none-eabi/newlib/libc.a libnewlib-arm-none-eabi
          need /usr/lib/arm-none-eabi/include/c++ libstdc++-arm-none-eabi-newlib
          need cmake cmake ;;
    qemu) need qemu-system-arm qemu-system-arm ;;
    node) need node nodejs; need npm npm ;;
    *)    echo "toolchain.sh: unknown group '$what' (arm, qemu, node)" >&2; exit 2 ;;
  esac
done

[[ ${#pkgs[@]} -eq 0 ]] && exit 0
if [[ $(id -u) -ne 0 ]] || ! command -v apt-get >/dev/null 2>&1; then
  echo "missing build tools: run  sudo apt-get install -y ${pkgs[*]}" >&2
  exit 1
fi
echo "installing ${pkgs[*]} (apt-get)" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get install -y -q --no-install-recommends "${pkgs[@]}" >/dev/null \
  || { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends "${pkgs[@]}" >/dev/null; }
