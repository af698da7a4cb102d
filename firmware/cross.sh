#!/usr/bin/env bash
# Cross-compile check of every board-independent firmware source (the `cross` target of
# firmware/Makefile): Due side with arm-none-eabi-g++ (Cortex-M3), ESP32 side with
# riscv64-unknown-elf-g++ for an ESP32-C3 (rv32imc, picolibc headers), -Wall -Wextra -Werror.
#
# Exit status: 0 = compiled with no warning; 1 = a compile failed or warned; 2 = a cross
# compiler (or the picolibc/newlib headers) is missing, with the Debian packages to install.
# `cross.sh --check` only checks the tools (0 or 2) and prints the packages when they miss.
set -uo pipefail
cd "$(dirname "$0")"

# Debian packages: compilers plus the C (and, for the Due stand-ins, C++) library headers.
PACKAGES="gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib gcc-riscv64-unknown-elf picolibc-riscv64-unknown-elf"

# A compiler alone is not enough: each must also find the library headers the sources use.
compiles() { printf '%s\n' "$2" | "$1" "${@:3}" -x c++ -fsyntax-only - 2>/dev/null; }
missing=()
ARM="${ARM_CXX:-arm-none-eabi-g++}"
RV="${RV_CXX:-riscv64-unknown-elf-g++}"
if ! command -v "$ARM" >/dev/null 2>&1; then
  missing+=("$ARM")
elif ! compiles "$ARM" '#include <deque>' -mcpu=cortex-m3 -mthumb; then
  missing+=("newlib/libstdc++ headers for $ARM")
fi
if ! command -v "$RV" >/dev/null 2>&1; then
  missing+=("$RV")
elif ! compiles "$RV" '#include <string.h>' -march=rv32imc -mabi=ilp32 --specs=picolibc.specs; then
  missing+=("picolibc headers for $RV")
fi
if [ ${#missing[@]} -gt 0 ]; then
  {
    echo "!!!!!!!!!! firmware cross-compile check NOT RUN: missing ${missing[*]} !!!!!!!!!!"
    echo "!!!!!!!!!! install: apt-get install -y $PACKAGES"
  } >&2
  exit 2
fi

[ "${1:-}" = "--check" ] && exit 0
make --no-print-directory cross || exit 1
