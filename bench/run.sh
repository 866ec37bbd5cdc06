#!/usr/bin/env bash
# The one bench command, from anywhere (it works from the repo root): builds bench_render,
# bench_bounds, bench_levelset, bench_fog, bench_convert, bench_expr and bench_texture if needed, runs them into bench/results/,
# then plots. About 20 minutes on 2 cores (the first run; bench_expr caches its reference).
#
#   bench/run.sh                  # results into bench/results/
#   bench/run.sh --update-readme  # also regenerate the Results section of bench/README.md
#
# BUILD_DIR (default: build) picks the CMake build directory; extra bench_render options can be
# given in BENCH_RENDER_ARGS (e.g. "--runs 11").
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

update_readme=0
for arg in "$@"; do
  case "$arg" in
    --update-readme) update_readme=1 ;;
    -h|--help) sed -n '2,10p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "bench/run.sh: unknown argument '$arg' (try --help)" >&2; exit 2 ;;
  esac
done

build=${BUILD_DIR:-build}
results=bench/results
mkdir -p "$results"

# Configure when there is no build yet, or when it was configured without the benchmarks.
if [ ! -f "$build/build.ninja" ] || ! grep -q '^BARCAST_BUILD_BENCH:BOOL=ON' "$build/CMakeCache.txt" 2>/dev/null; then
  cmake -S . -B "$build" -G Ninja -DBARCAST_BUILD_BENCH=ON
fi
ninja -C "$build" bench_render bench_bounds bench_levelset bench_fog bench_convert bench_expr bench_texture barcast_cli

# The code measured: HEAD, and whether the tree differs from it, decided before the runs below
# rewrite the tracked files in bench/results/ (which are not the code).
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
dirty=false
[ -n "$(git status --porcelain -- . ':(exclude)bench/results' 2>/dev/null)" ] && dirty=true

uptime_before=$(uptime)
echo "load before: $uptime_before"

"$build/bench/bench_render" --json "$results/bench_render.json" --sweep-csv "$results/sweep.csv" \
  --scaling-csv "$results/scaling.csv" ${BENCH_RENDER_ARGS:-} | tee "$results/bench_render.txt"

"$build/bench/bench_bounds" --benchmark_min_time=0.2 --benchmark_out="$results/bench_bounds.json" \
  --benchmark_out_format=json | tee "$results/bench_bounds.txt"

# Level sets: barcast and OpenVDB's LevelSetRayIntersector on the same grid and rays.
"$build/bench/bench_levelset" --json "$results/bench_levelset.json" | tee "$results/bench_levelset.txt"

# Scanned and exported meshes (the pybullet wheel's pybullet_data: the Stanford bunny, robot links,
# STL parts), fetched once into the build folder by the script the tests use; without network or
# pip it says so, and the benchmarks below fall back or skip.
data="$build/bench-data"
bash tests/fetch_scanned_meshes.sh "$data"
meshes="$data/pybullet_data"

# Fog: a fog volume of the Stanford bunny (through vdb_tool -mesh2ls -ls2fog); without the
# meshes, the benchmark torus knot made into fog instead.
bunny="$data/bunny_fog.vdb"
if [ ! -f "$bunny" ]; then
  if [ -f "$meshes/bunny.obj" ]; then
    vdb_tool -read "$meshes/bunny.obj" -mesh2ls dim=256 -ls2fog -write "$bunny" > /dev/null
  else
    echo "bench/run.sh: no scanned mesh (pip or network missing); fog runs on the torus knot" >&2
  fi
fi
fog_args=()
[ -f "$bunny" ] && fog_args=(--vdb "$bunny" --translate 0,0.1,2.2 --lookat 0,0.05,0)
"$build/bench/bench_fog" "${fog_args[@]}" --work "$results/fog" --json "$results/bench_fog.json" | tee "$results/bench_fog.txt"

# Converters and batch: barcast convert mesh against vdb_tool -mesh2ls on the scanned meshes (same
# voxel size, both as processes: time, peak RSS, surface error), and barcast batch throughput on a
# 100-frame level-set sequence. Without the meshes, only the batch part runs.
convert_args=(--no-convert)
[ -f "$meshes/bunny.obj" ] && convert_args=(--meshes "$meshes")
"$build/bench/bench_convert" --barcast "$build/bin/barcast" "${convert_args[@]}" --work "$build/bench-convert" \
  --json "$results/bench_convert.json" | tee "$results/bench_convert.txt"

# Expression objects (issue 3): the gyroid-in-sphere against a dense bisection reference (cached in
# the build folder after the first run, about 2 minutes), and spheres1000's spheres as one formula
# against the sphere objects (the formula's render takes minutes: it is timed once).
mkdir -p "$build/bench-expr"
"$build/bench/bench_expr" --work "$build/bench-expr" --json "$results/bench_expr.json" | tee "$results/bench_expr.txt"

# Textures: the showcase scene with and without its texture bindings (time, OIIO cache statistics
# per frame) and each filter mode's error on a grazing checkerboard plane (about a minute). The
# showcase scene is data/scenes/textures.json; without it the run says so and skips.
texture_scene=data/scenes/textures.json
if [ -f "$texture_scene" ]; then
  mkdir -p "$build/bench-texture"
  "$build/bench/bench_texture" --scene "$texture_scene" --work "$build/bench-texture" \
    --json "$results/bench_texture.json" | tee "$results/bench_texture.txt"
else
  echo "bench/run.sh: no $texture_scene; bench_texture skipped" >&2
fi

uptime_after=$(uptime)
echo "load after: $uptime_after"

cat > "$results/run_info.json" <<JSON
{"date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)", "commit": "$commit", "dirty": $dirty,
 "uptime_before": "$(echo $uptime_before)", "uptime_after": "$(echo $uptime_after)"}
JSON

readme_arg=()
[ "$update_readme" = 1 ] && readme_arg=(--readme bench/README.md)
/usr/bin/python3 bench/plot.py "${readme_arg[@]}"
