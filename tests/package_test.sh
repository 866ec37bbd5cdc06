#!/usr/bin/env bash
# Installs the build tree into a scratch prefix and builds a consumer with find_package(barcast).
set -euo pipefail
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT
cmake --install "$BUILD_DIR" --prefix "$prefix/install" > /dev/null
cmake -S "$SOURCE_DIR/tests/package" -B "$prefix/build" -G Ninja -DCMAKE_PREFIX_PATH="$prefix/install" \
  -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$prefix/build" > /dev/null
"$prefix/build/consumer"
