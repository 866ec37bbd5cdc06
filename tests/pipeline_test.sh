#!/usr/bin/env bash
# barcast convert and barcast batch end to end: outputs, reports, exit codes, messages, resuming,
# sharding, a corrupt frame in a sequence, and a killed batch that leaves nothing partial.
set -u
fail=0
check() { if ! eval "$2"; then echo "FAIL: $1"; fail=1; else echo "ok: $1"; fi; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
PY=/usr/bin/python3
json() { $PY -c "import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if ($2) else 1)" "$1"; }

# ---- convert mesh: a sphere of radius 1 (icosphere, 1280 triangles) written as OBJ.
$PY - "$dir/sphere.obj" "$dir/open.obj" <<'PY'
import math, sys
t = (1 + 5 ** 0.5) / 2
P = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
     (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
P = [list(p) for p in P]
for _ in range(3):
    mid, G = {}, []
    def m(a, b):
        k = (min(a, b), max(a, b))
        if k not in mid:
            P.append([(P[a][i] + P[b][i]) / 2 for i in range(3)]); mid[k] = len(P) - 1
        return mid[k]
    for a, b, c in F:
        ab, bc, ca = m(a, b), m(b, c), m(c, a)
        G += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    F = G
P = [[x / math.sqrt(sum(y * y for y in p)) for x in p] for p in P]
def write(path, faces):
    with open(path, "w") as f:
        for p in P: f.write("v %.9f %.9f %.9f\n" % tuple(p))
        for a, b, c in faces: f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))
write(sys.argv[1], F)
write(sys.argv[2], [f for f in F if min(P[v][2] for v in f) < 0.8])  # a cap cut off: a hole
PY
"$BARCAST" convert mesh "$dir/sphere.obj" "$dir/sphere.vdb" --voxel-size 0.05 --report "$dir/sphere.json" --fog "$dir/sphere_fog.vdb" 2> "$dir/err.txt"; rc=$?
check "convert mesh writes a level set and a fog volume" '[ $rc -eq 0 ] && "$BARCAST" info "$dir/sphere.vdb" | grep -q "surface *level set" && "$BARCAST" info "$dir/sphere_fog.vdb" | grep -q "density *fog volume"'
check "convert mesh reports topology, sign and surface error" 'json "$dir/sphere.json" "d[\"mesh\"][\"closed\"] and d[\"mesh\"][\"input_polygons\"] == 1280 and d[\"level_set\"][\"sign\"] == \"flood\" and d[\"surface_error_voxels\"][\"mean\"] < 0.05 and d[\"surface_error_voxels\"][\"outside_band\"] == 0"'
check "convert mesh prints the surface error" 'grep -q "surface error over 100000 mesh samples" "$dir/err.txt"'
# The level set's zero crossing is the unit sphere: phi at radius 1 is within a facet's sag.
check "the level set is the unit sphere" '$PY -c "
import sys, pyopenvdb as vdb
g = vdb.read(sys.argv[1], \"surface\"); a = g.getConstAccessor()
v = g.transform.voxelSize()[0]
phi0, phi_in = a.getValue((20, 0, 0)), a.getValue((19, 0, 0))
sys.exit(0 if abs(phi0) < 0.2 * v and phi_in < 0 else 1)" "$dir/sphere.vdb"'
"$BARCAST" render "$dir/sphere.vdb" "$dir/sphere.png" --res 64x64 --translate 0,0,4 -q; rc=$?
check "the converted level set renders" '[ $rc -eq 0 ] && [ -s "$dir/sphere.png" ]'

"$BARCAST" convert mesh "$dir/open.obj" "$dir/open.vdb" --dim 40 --report "$dir/open.json" -q; rc=$?
check "a mesh with a hole is signed by the winding number" '[ $rc -eq 0 ] && json "$dir/open.json" "not d[\"mesh\"][\"closed\"] and d[\"mesh\"][\"holes\"] == 1 and d[\"level_set\"][\"sign\"] == \"winding\""'

"$BARCAST" convert mesh "$dir/sphere.obj" "$dir/sphere_auto.vdb" --dim 40 --renormalize auto --report "$dir/auto.json" -q; rc=$?
check "--renormalize auto skips the pass for a clean closed mesh" '[ $rc -eq 0 ] && json "$dir/auto.json" "d[\"level_set\"][\"renormalized\"] is False and d[\"level_set\"][\"self_intersecting\"] is False"'
check "the default renormalizes, as vdb_tool" 'json "$dir/sphere.json" "d[\"level_set\"][\"renormalized\"] is True"'
"$BARCAST" convert mesh "$dir/sphere.obj" "$dir/x.vdb" --renormalize sometimes 2> "$dir/err.txt"; rc=$?
check "a bad --renormalize exits 2" '[ $rc -eq 2 ] && grep -q "expected auto, on or off" "$dir/err.txt" && [ ! -e "$dir/x.vdb" ]'

printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n' > "$dir/bad.obj"
"$BARCAST" convert mesh "$dir/bad.obj" "$dir/bad.vdb" 2> "$dir/err.txt"; rc=$?
check "a bad mesh exits 2 naming the file and line, writes nothing" '[ $rc -eq 2 ] && grep -q "bad.obj: line 4: face index 7 refers to no vertex" "$dir/err.txt" && [ ! -e "$dir/bad.vdb" ]'
"$BARCAST" convert mesh "$dir/sphere.obj" "$dir/sphere.png" 2> "$dir/err.txt"; rc=$?
check "a non-.vdb output is refused" '[ $rc -eq 2 ] && grep -q "must be a .vdb file" "$dir/err.txt"'
"$BARCAST" convert mesh "$dir/sphere.obj" "$dir/x.vdb" --dim 10 --voxel-size 0.1 2> "$dir/err.txt"; rc=$?
check "--dim with --voxel-size is refused" '[ $rc -eq 2 ] && grep -q "not both" "$dir/err.txt"'
check "convert leaves no temporaries" '[ -z "$(ls -A "$dir" | grep "\.tmp-")" ]'

# ---- convert volume: a dense ball (density 1 - r/20, 64^3) as .npy, big-endian u16 raw and PNG slices.
$PY - "$dir" <<'PY'
import sys, numpy as np, OpenImageIO as oiio
z, y, x = np.mgrid[0:64, 0:64, 0:64]
d = np.clip(1 - np.sqrt((x - 32) ** 2 + (y - 32) ** 2 + (z - 32) ** 2) / 20, 0, 1).astype(np.float32)
np.save(sys.argv[1] + "/ball.npy", d)
(d * 65535).round().astype(">u2").tofile(sys.argv[1] + "/ball.raw")
for k in range(64):
    out = oiio.ImageOutput.create("png")
    out.open("%s/slice.%03d.png" % (sys.argv[1], k), oiio.ImageSpec(64, 64, 1, "uint8"))
    out.write_image((d[k] * 255).round().astype(np.uint8))
    out.close()
PY
"$BARCAST" convert volume "$dir/ball.npy" "$dir/ball_fog.vdb" --report "$dir/ball_fog.json" -q; rc=$?
check "convert volume makes a sparse fog volume and reports memory" '[ $rc -eq 0 ] && json "$dir/ball_fog.json" "d[\"class\"] == \"fog volume\" and d[\"dense_bytes\"] == 64**3 * 4 and 0 < d[\"grid_bytes\"] < d[\"dense_bytes\"] and abs(d[\"active_voxels\"] - 4 / 3 * 3.14159 * 20**3) < 0.03 * 4 / 3 * 3.14159 * 20**3"'
"$BARCAST" convert volume "$dir/ball.raw" "$dir/ball_ls.vdb" --dims 64x64x64 --type u16 --big-endian --scale 1.5259e-5 --level-set 0.5 --voxel-size 0.1 -q; rc=$?
check "a raw volume becomes a level set of its iso surface" '[ $rc -eq 0 ] && $PY -c "
import sys, pyopenvdb as vdb
g = vdb.read(sys.argv[1], \"surface\"); a = g.getConstAccessor()
# iso 0.5 of 1 - r/20 is r = 10 voxels around voxel 32: the zero crossing between voxels 41 and 43.
sys.exit(0 if g.gridClass == vdb.GridClass.LEVEL_SET and a.getValue((32, 32, 32)) < 0 and a.getValue((41, 32, 32)) < 0 < a.getValue((43, 32, 32)) else 1)" "$dir/ball_ls.vdb"'
"$BARCAST" convert volume "$dir/slice.###.png" "$dir/ball_png.vdb" --slices 0-63 --report "$dir/ball_png.json" -q; rc=$?
check "an image sequence is read slice by slice" '[ $rc -eq 0 ] && json "$dir/ball_png.json" "d[\"dims\"] == [64, 64, 64] and d[\"type\"] == \"u8\""'
"$BARCAST" convert volume "$dir/ball.raw" "$dir/bad_raw.vdb" --dims 64x64x65 --type u16 2> "$dir/err.txt"; rc=$?
check "a raw volume of the wrong size exits 2 saying what it needs" '[ $rc -eq 2 ] && grep -q "ball.raw: file has 524288 bytes, --dims 64x64x65 of u16 needs 532480" "$dir/err.txt" && [ ! -e "$dir/bad_raw.vdb" ]'
head -c 100 "$dir/ball.npy" > "$dir/cut.npy"
"$BARCAST" convert volume "$dir/cut.npy" "$dir/cut.vdb" 2> "$dir/err.txt"; rc=$?
check "a truncated .npy exits 2 naming it" '[ $rc -eq 2 ] && grep -q "cut.npy: " "$dir/err.txt" && [ ! -e "$dir/cut.vdb" ]'

# ---- batch: a 20-frame level-set sequence; frame 7 is corrupt.
mkdir -p "$dir/seq"
$PY - "$dir/seq" <<'PY'
import sys, pyopenvdb as vdb
for f in range(1, 21):
    g = vdb.createLevelSetSphere(radius=0.5 + 0.02 * f, voxelSize=0.05)
    g.name = "surface"
    vdb.write("%s/ball.%04d.vdb" % (sys.argv[1], f), grids=[g])
PY
head -c 300 "$dir/seq/ball.0007.vdb" > "$dir/seq/cut" && mv "$dir/seq/cut" "$dir/seq/ball.0007.vdb"
job=(batch --step render --input "$dir/seq/ball.####.vdb" --output "$dir/out/ball.####.png" --args "--res 48x32 --translate 0,0,3")
batch=("${job[@]}" --frames 1-20)
"$BARCAST" "${batch[@]}" --jobs 2 --report "$dir/report.json" 2> "$dir/err.txt"; rc=$?
check "with --jobs 2 each render is given its share of the cores" 'json "$dir/report.json" "all(\"--threads\" in t[\"argv\"] for t in d[\"tasks\"])"'
check "batch renders the 19 good frames and exits 1" '[ $rc -eq 1 ] && [ "$(ls "$dir/out" | wc -l)" -eq 19 ] && [ ! -e "$dir/out/ball.0007.png" ]'
check "the report names frame 7 and why" 'json "$dir/report.json" "d[\"summary\"][\"done\"] == 19 and d[\"summary\"][\"failed\"] == 1 and [t[\"frame\"] for t in d[\"tasks\"] if t[\"status\"] == \"failed\"] == [7] and \"ball.0007.vdb: truncated VDB file\" in [t for t in d[\"tasks\"] if t[\"frame\"] == 7][0][\"error\"]"'
check "stderr names the failed frame" 'grep -q "failed: job \"render\" frame 7: .*ball.0007.vdb: truncated" "$dir/err.txt"'
"$BARCAST" "${batch[@]}" --report "$dir/report2.json" -q 2> /dev/null; rc=$?
check "a rerun renders nothing new" '[ $rc -eq 1 ] && json "$dir/report2.json" "d[\"summary\"][\"done\"] == 0 and d[\"summary\"][\"skipped\"] == 19 and d[\"summary\"][\"failed\"] == 1"'
touch "$dir/seq/ball.0003.vdb"
"$BARCAST" "${batch[@]}" --report "$dir/report3.json" -q 2> /dev/null
check "a changed input is rendered again" 'json "$dir/report3.json" "[t[\"frame\"] for t in d[\"tasks\"] if t[\"status\"] == \"done\"] == [3]"'
"$BARCAST" "${job[@]}" --force --frames 1-4 --report "$dir/report4.json" -q 2> /dev/null; rc=$?
check "--force redoes up-to-date frames" '[ $rc -eq 0 ] && json "$dir/report4.json" "d[\"summary\"][\"done\"] == 4"'

# Shards: 0/3, 1/3, 2/3 together are every frame once.
for i in 0 1 2; do
  "$BARCAST" "${batch[@]}" --force --shard $i/3 --report "$dir/shard$i.json" -q 2> /dev/null
done
check "shards partition the frames" '$PY -c "
import json, sys
frames = [t[\"frame\"] for i in range(3) for t in json.load(open(\"%s/shard%d.json\" % (sys.argv[1], i)))[\"tasks\"]]
sys.exit(0 if sorted(frames) == list(range(1, 21)) else 1)" "$dir"'
"$BARCAST" "${batch[@]}" --shard 3/3 2> "$dir/err.txt"; rc=$?
check "a bad shard exits 2" '[ $rc -eq 2 ] && grep -q "3/3" "$dir/err.txt"'

# A manifest with an error names the manifest and the JSON path; nothing runs.
printf '{"jobs": [{"name": "a", "step": "render", "input": "ball.####.vdb", "output": "o.####.png", "frames": "1-5x0"}]}' > "$dir/seq/bad.json"
"$BARCAST" batch "$dir/seq/bad.json" 2> "$dir/err.txt"; rc=$?
check "a bad manifest exits 2 naming the JSON path" '[ $rc -eq 2 ] && grep -q "bad.json: (root).jobs\[0\].frames" "$dir/err.txt"'

# A manifest: convert a mesh, then render the result (the render waits for the conversion).
cat > "$dir/manifest.json" <<JSON
{"defaults": {"args": []},
 "jobs": [
  {"name": "mesh", "step": "convert-mesh", "input": "sphere.obj", "output": "m/sphere.vdb", "args": ["--dim", "32"]},
  {"name": "look", "step": "render", "input": "m/sphere.vdb", "output": "m/sphere.png", "args": ["--res", "32x32", "--translate", "0,0,4"]}]}
JSON
"$BARCAST" batch "$dir/manifest.json" --jobs 2 --report "$dir/mreport.json" -q 2> /dev/null; rc=$?
check "a manifest converts then renders" '[ $rc -eq 0 ] && [ -s "$dir/m/sphere.png" ] && json "$dir/mreport.json" "d[\"summary\"][\"done\"] == 2"'

# ---- A killed batch leaves no partial output: SIGTERM in the middle of slow frames.
"$BARCAST" batch --step render --input "$dir/seq/ball.####.vdb" --output "$dir/slow/ball.####.exr" --frames 1-6,8-12 \
  --args "--res 1400x1400 --translate 0,0,3" --report "$dir/killed.json" -q 2> "$dir/kill_err.txt" &
pid=$!
sleep 1.5
kill -TERM $pid
wait $pid; rc=$?
check "a killed batch exits 143 and says so" '[ $rc -eq 143 ] && grep -q "interrupted by signal 15" "$dir/kill_err.txt"'
check "the killed batch reports interrupted frames" 'json "$dir/killed.json" "d[\"summary\"][\"failed\"] >= 1 and all(t[\"error\"] == \"interrupted\" for t in d[\"tasks\"] if t[\"status\"] == \"failed\")"'
check "no temporaries or partial images remain" '[ -z "$(ls -A "$dir/slow" 2>/dev/null | grep -v "^ball\.[0-9]*\.exr$")" ] && for f in "$dir"/slow/*.exr; do [ -e "$f" ] || continue; idiff "$f" "$f" > /dev/null || exit 1; done'
sleep 0.5
check "no barcast process outlives the batch" '! pgrep -f "$dir/seq/ball" > /dev/null'

exit $fail
