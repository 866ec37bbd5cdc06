#!/usr/bin/env bash
# The barcast command end to end: outputs, stats, exit codes, messages, and nothing half-written.
set -u
fail=0
check() { if ! eval "$2"; then echo "FAIL: $1"; fail=1; else echo "ok: $1"; fi; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT

"$BARCAST" --help > "$dir/help.txt"; rc=$?
check "--help exits 0 and lists render" '[ $rc -eq 0 ] && grep -q render "$dir/help.txt"'
"$BARCAST" render --help > "$dir/rhelp.txt"
check "render --help lists every option" 'for o in --res --threads --tolerance --stats --quiet --ocio; do grep -q -- "$o" "$dir/rhelp.txt" || exit 1; done'

"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/s.exr" --res 96x64 --threads 2 --stats "$dir/s.json" -q; rc=$?
check "render writes an EXR" '[ $rc -eq 0 ] && [ -s "$dir/s.exr" ]'
check "stats have every field" 'for k in render_seconds load_seconds pixels hit_pixels bar_tests depth_steps point_evals threads; do grep -q "\"$k\"" "$dir/s.json" || exit 1; done'
check "stats count the pixels" 'grep -q "\"pixels\": 6144" "$dir/s.json"'
"$BARCAST" render "$DATA/scenes/tanglecube.json" -o "$dir/t.png" --res 64x64 -q; rc=$?
check "render writes a PNG" '[ $rc -eq 0 ] && [ "$(head -c 4 "$dir/t.png" | tail -c 3)" = "PNG" ]'

"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/zn.exr" --res 32x32 --aovs z,n -q; rc=$?
check "--aovs z,n writes an EXR" '[ $rc -eq 0 ] && [ -s "$dir/zn.exr" ]'
"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/zn.png" --res 32x32 --aovs z 2> "$dir/err.txt"; rc=$?
check "--aovs without rgba for a PNG exits 2" '[ $rc -eq 2 ] && grep -q "display image" "$dir/err.txt" && [ ! -e "$dir/zn.png" ]'
"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/q.exr" --aovs z,depth 2> "$dir/err.txt"; rc=$?
check "unknown AOV exits 2" '[ $rc -eq 2 ] && grep -q "unknown AOV \"depth\"" "$dir/err.txt"'

cat > "$dir/cam.py" <<'PY'
import sys, OpenImageIO as oiio
spec = oiio.ImageInput.open(sys.argv[1]).spec()
def apply(m, p):  # row-vector convention: p' = p * M
    v = [sum(p[k] * m[4 * k + c] for k in range(4)) for c in range(4)]
    return [x / v[3] for x in v[:3]]
cam, ndc = spec.getattribute("worldtocamera"), spec.getattribute("worldtoscreen")
# sphere.json at 96x64: orthographic, eye at (0, 0, 1) looking at the origin, 3 x 2 units, near 0, far 2.
ok = all(abs(a - b) < 1e-6 for a, b in zip(apply(cam, [0, 0, 0, 1]), [0, 0, -1]))
ok &= all(abs(a - b) < 1e-6 for a, b in zip(apply(ndc, [1.5, 1, 0, 1]), [1, 1, 0]))
sys.exit(0 if ok else 1)
PY
check "EXR header carries the camera" '/usr/bin/python3 "$dir/cam.py" "$dir/s.exr"'

printf '{"objects": [{"type": "sphere", "radius": -1}]}' > "$dir/bad.json"
"$BARCAST" render "$dir/bad.json" -o "$dir/bad.exr" 2> "$dir/err.txt"; rc=$?
check "bad scene exits 2" '[ $rc -eq 2 ]'
check "bad scene names file and JSON path" 'grep -q "bad.json: (root).objects\[0\].radius: expected a positive number" "$dir/err.txt"'
check "bad scene writes nothing" '[ ! -e "$dir/bad.exr" ]'

"$BARCAST" render "$dir/missing.json" -o "$dir/m.exr" 2> "$dir/err.txt"; rc=$?
check "missing scene exits 2 with its name" '[ $rc -eq 2 ] && grep -q "missing.json: cannot open" "$dir/err.txt"'
"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/r.exr" --res 12by4 2> "$dir/err.txt"; rc=$?
check "bad --res exits 2" '[ $rc -eq 2 ] && grep -q "expected WIDTHxHEIGHT" "$dir/err.txt" && [ ! -e "$dir/r.exr" ]'
echo keep > "$dir/keep.xyz"
"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/keep.xyz" --res 8x8 -q 2> "$dir/err.txt"; rc=$?
check "unknown output format exits 2 and keeps the old file" '[ $rc -eq 2 ] && [ "$(cat "$dir/keep.xyz")" = keep ]'
check "no temporary files left behind" '[ -z "$(ls -A "$dir" | grep tmp)" ]'
"$BARCAST" render "$DATA/scenes/sphere.json" -o "$dir/s.exr" --threads -3 2> /dev/null; rc=$?
check "negative --threads is refused" '[ $rc -ne 0 ]'

exit $fail
