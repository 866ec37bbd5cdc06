#!/usr/bin/env bash
# Builds a consumer with find_package(barcast) twice: against the build tree installed into a
# scratch prefix, and against the build tree itself (barcast_DIR=<build>/lib, no install).
set -euo pipefail
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
cmake --install "$BUILD_DIR" --prefix "$prefix/install" > /dev/null
cmake -S "$SOURCE_DIR/tests/package" -B "$prefix/build" -G Ninja -DCMAKE_PREFIX_PATH="$prefix/install" \
  -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$prefix/build" > /dev/null
"$prefix/build/consumer"
cmake -S "$SOURCE_DIR/tests/package" -B "$prefix/build-tree" -G Ninja -Dbarcast_DIR="$BUILD_DIR/lib" \
  -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$prefix/build-tree" > /dev/null
"$prefix/build-tree/consumer"
