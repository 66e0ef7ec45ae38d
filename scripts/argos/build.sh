#!/usr/bin/env bash
# Build ARGoS 3 (headless: no Qt, no documentation) and the BCLab CPFA-ARGoS controller
# from source directories you give, into a build directory of your choice. A reference
# tool for comparing our world with ARGoS (scripts/argos/README.md), never a dependency
# of swarm-forage: nothing of either project is copied into this repository
# (CPFA-ARGoS carries no licence).
#
#   scripts/argos/build.sh ARGOS3_SRC CPFA_ARGOS_SRC BUILD_DIR
#
# ARGOS3_SRC: a checkout of github.com/ilpincy/argos3 at a release CPFA-ARGoS builds
# against, 3.0.0-beta55 or older (it finds ARGoS by pkg-config, gone in beta58, and Lua
# by ARGoS's FindLua52, gone in beta56); 3.0.0-beta53 is the release of CPFA-ARGoS's last
# commit's time. CPFA_ARGOS_SRC: a checkout of
# github.com/BCLab-UNM/CPFA-ARGoS. On Debian the compilers and libraries come from
#   apt-get install cmake g++ pkg-config libfreeimage-dev libfreeimageplus-dev liblua5.2-dev lua5.2
# BUILD_DIR gets prefix/ (ARGoS installed: bin/argos3, lib/, share/), cpfa/ (CPFA-ARGoS's
# controller and loop-function libraries), loop/ (ours, scripts/argos/loop), gcfa/ (our GCFA
# controller, scripts/argos/gcfa), probe/ and versions.txt with both commits.
set -euo pipefail

if [ $# -ne 3 ]; then
  sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
argos_src=$(realpath "$1")
cpfa_src=$(realpath "$2")
out=$(realpath -m "$3")
jobs=${JOBS:-$(nproc)}

for f in "$argos_src/src/CMakeLists.txt" "$cpfa_src/source/CPFA/CPFA_controller.cpp"; do
  [ -f "$f" ] || { echo "build.sh: $f not found: is that the right checkout?" >&2; exit 2; }
done
[ -f "$argos_src/src/scripts/argos3.pc.in" ] && [ -f "$argos_src/src/cmake/FindLua52.cmake" ] || {
  echo "build.sh: this ARGoS is too new for CPFA-ARGoS (no pkg-config file or no FindLua52):" >&2
  echo "  git -C $argos_src checkout 3.0.0-beta53" >&2
  exit 2
}
for tool in cmake g++ pkg-config; do
  command -v "$tool" >/dev/null || { echo "build.sh: $tool is missing (see the apt-get line above)" >&2; exit 2; }
done

mkdir -p "$out/argos-build" "$out/cpfa"
prefix="$out/prefix"

# each step's output goes to its log; a failing step shows the end of its log
step() {
  local log="$out/$1.log"
  shift
  "$@" >"$log" 2>&1 || { tail -n 30 "$log" >&2; echo "build.sh: failed; all of it in $log" >&2; exit 1; }
}

echo "== ARGoS 3 from $argos_src"
step argos-cmake cmake -S "$argos_src/src" -B "$out/argos-build" \
  -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$prefix" \
  -DARGOS_BUILD_FOR=simulator \
  -DARGOS_DOCUMENTATION=OFF \
  -DARGOS_INSTALL_LDSOCONF=OFF \
  -DCMAKE_CXX_FLAGS="-include limits" # (a beta53 header needs <limits> under GCC >= 11)
step argos-make make -C "$out/argos-build" -j"$jobs"
step argos-install make -C "$out/argos-build" install

echo "== CPFA-ARGoS from $cpfa_src"
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
step cpfa-cmake cmake -S "$cpfa_src" -B "$out/cpfa" -DCMAKE_BUILD_TYPE=Release -DBUILD_EVOLVER=NO
step cpfa-make make -C "$out/cpfa" -j"$jobs"

echo "== our loop functions (scripts/argos/loop)"
here=$(dirname "$(realpath "$0")")
step loop-cmake cmake -S "$here/loop" -B "$out/loop" -DCPFA_SRC="$cpfa_src" -DCPFA_BUILD="$out/cpfa"
step loop-make make -C "$out/loop"

echo "== our GCFA controller and its loop functions (scripts/argos/gcfa)"
step gcfa-cmake cmake -S "$here/gcfa" -B "$out/gcfa" -DCPFA_SRC="$cpfa_src" -DCPFA_BUILD="$out/cpfa" -DLOOP_BUILD="$out/loop"
step gcfa-make make -C "$out/gcfa"

echo "== the motion probe (scripts/argos/probe)"
step probe-cmake cmake -S "$here/probe" -B "$out/probe"
step probe-make make -C "$out/probe"

{
  echo "argos3 $(git -C "$argos_src" rev-parse HEAD 2>/dev/null || echo unknown)"
  echo "argos3-version $(git -C "$argos_src" describe --tags 2>/dev/null || echo unknown)"
  echo "cpfa-argos $(git -C "$cpfa_src" rev-parse HEAD 2>/dev/null || echo unknown)"
} >"$out/versions.txt"
echo "== built: $prefix/bin/argos3, $out/cpfa, $out/loop, $out/gcfa and $out/probe; versions in $out/versions.txt"
