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

# A sphere whose silhouette passes 1e-12 inside a few pixel centres, at tolerance 1e-12: rounding
# decides those grazing rays, so their depths cannot be certified; the command says so and counts them.
r=$(/usr/bin/python3 -c 'x = -1 + 45.5 / 30; y = -1 + 29.5 / 30; print("%.17g" % (x * x + y * y + 1e-12) ** 0.5)')
printf '{"image": {"width": 60, "height": 60}, "tolerance": 1e-12, "camera": {"type": "orthographic", "position": [0, 0, 1], "look_at": [0, 0, 0], "height": 2, "near": 0, "far": 2}, "objects": [{"type": "sphere", "radius": %s}]}' "$r" > "$dir/graze.json"
"$BARCAST" render "$dir/graze.json" -o "$dir/graze.exr" --stats "$dir/graze_stats.json" 2> "$dir/err.txt"; rc=$?
check "grazing rays at a fine tolerance: a warning, a count, exit 0" '[ $rc -eq 0 ] && [ -s "$dir/graze.exr" ] && grep -q "could not be certified within the tolerance" "$dir/err.txt" && /usr/bin/python3 -c "import json, sys; sys.exit(0 if 0 < json.load(open(sys.argv[1]))[\"unreachable_tolerance_pixels\"] <= 64 else 1)" "$dir/graze_stats.json"'

# barcast info: a .vdb file's grids from metadata; bad files exit 2 naming the file.
/usr/bin/python3 - "$dir/grids.vdb" <<'PY'
import sys, pyopenvdb as vdb
ls = vdb.createLevelSetSphere(radius=1.0, voxelSize=0.1)
ls.name = "ball"
vel = vdb.Vec3SGrid()
vel.name = "wind"
vel.fill((0, 0, 0), (7, 7, 7), (1, 0, 0))
vdb.write(sys.argv[1], grids=[ls, vel])
PY
"$BARCAST" info "$dir/grids.vdb" > "$dir/info.txt" 2> "$dir/err.txt"; rc=$?
check "info lists the grids and exits 0" '[ $rc -eq 0 ] && grep -q "ball *level set *float" "$dir/info.txt" && grep -q "wind .*vec3s *512 " "$dir/info.txt"'
"$BARCAST" info "$dir/grids.vdb" --json > "$dir/info.json"; rc=$?
check "info --json is JSON with the grids" '[ $rc -eq 0 ] && /usr/bin/python3 -c "import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if [g[\"name\"] for g in d[\"grids\"]] == [\"ball\", \"wind\"] and d[\"grids\"][1][\"active_voxel_count\"] == 512 else 1)" "$dir/info.json"'
"$BARCAST" info "$dir/nothere.vdb" 2> "$dir/err.txt"; rc=$?
check "info on a missing file exits 2 with its name" '[ $rc -eq 2 ] && grep -q "nothere.vdb: no such file" "$dir/err.txt"'
head -c 1000 "$dir/grids.vdb" > "$dir/cut.vdb"
"$BARCAST" info "$dir/cut.vdb" 2> "$dir/err.txt"; rc=$?
check "info on a truncated file exits 2 with its name" '[ $rc -eq 2 ] && grep -q "cut.vdb: truncated VDB file" "$dir/err.txt"'
echo "not voxels" > "$dir/text.vdb"
"$BARCAST" info "$dir/text.vdb" 2> "$dir/err.txt"; rc=$?
check "info on a text file exits 2 with its name" '[ $rc -eq 2 ] && grep -q "text.vdb: not a VDB file" "$dir/err.txt"'

# barcast render FILE.vdb: vdb_render's command line; level sets as surfaces, other grids as fog.
/usr/bin/python3 - "$dir/ball.vdb" <<'PY'
import sys, pyopenvdb as vdb
ls = vdb.createLevelSetSphere(radius=1.0, voxelSize=0.02)
ls.name = "ball"
vdb.write(sys.argv[1], grids=[ls])
PY
vdb_tool -sphere r=1.0 dim=40 -ls2fog -write "$dir/fog.vdb" > /dev/null 2>&1
"$BARCAST" render "$dir/ball.vdb" "$dir/ball.exr" -res 64x48 -translate 0,0,4 -cpus 2 -q --stats "$dir/ball.json"; rc=$?
check "render FILE.vdb OUT with vdb_render options writes an EXR" '[ $rc -eq 0 ] && [ -s "$dir/ball.exr" ]'
cat > "$dir/z.py" <<'PY'
import sys, math, OpenImageIO as oiio
img = oiio.ImageBuf(sys.argv[1])
spec = img.spec()
z = spec.channelindex("Z")
centre = img.getpixel(32, 24)[z]
corner = img.getpixel(0, 0)[z]
# Camera at z = 4 looking at the ball (radius 1): the centre pixel is 3 away, the corner misses.
sys.exit(0 if abs(centre - 3.0) < 0.02 and math.isinf(corner) and spec.width == 64 and spec.height == 48 else 1)
PY
check "the .vdb render sees the level set where it is" '/usr/bin/python3 "$dir/z.py" "$dir/ball.exr"'
cat > "$dir/zc.py" <<'PY'
import sys, OpenImageIO as oiio
img = oiio.ImageBuf(sys.argv[1])
centre = img.getpixel(img.spec().width // 2, img.spec().height // 2)[img.spec().channelindex("Z")]
sys.exit(0 if abs(centre - float(sys.argv[2])) < 0.02 else 1)
PY
"$BARCAST" render "$dir/ball.vdb" "$dir/iso.exr" -res 64x48 -translate 0,0,4 -isovalue 0.03 -q; rc=$?
check "-isovalue moves the surface out by that much (within the narrow band)" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/zc.py" "$dir/iso.exr" 2.97'
"$BARCAST" render "$dir/ball.vdb" "$dir/rot.exr" -res 64x48 -translate 0,0,-4 -rotate 0,180,0 -q; rc=$?
check "-rotate turns the camera (0,180,0 looks down +z)" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/zc.py" "$dir/rot.exr" 3.0'
"$BARCAST" render "$dir/ball.vdb" "$dir/ortho.exr" -res 64x48 -translate 0,0,4 -camera ortho -frame 3 -q; rc=$?
check "-camera ortho -frame renders the level set" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/zc.py" "$dir/ortho.exr" 3.0'
"$BARCAST" render "$dir/ball.vdb" "$dir/badv.exr" -translate 0,x,4 2> "$dir/err.txt"; rc=$?
check "a malformed -translate exits 2 and writes nothing" '[ $rc -eq 2 ] && grep -q "expected X,Y,Z" "$dir/err.txt" && [ ! -e "$dir/badv.exr" ]'
check "stats report the grid bar tests" 'grep -q "\"grid_bar_tests_decided_above_leaf_level\"" "$dir/ball.json"'
"$BARCAST" render "$dir/ball.vdb" "$dir/nogrid.exr" -name nosuch 2> "$dir/err.txt"; rc=$?
check "an unknown grid exits 2, names the file and grid, writes nothing" '[ $rc -eq 2 ] && grep -q "ball.vdb" "$dir/err.txt" && grep -q "nosuch" "$dir/err.txt" && [ ! -e "$dir/nogrid.exr" ]'
"$BARCAST" render "$dir/ball.vdb" "$dir/iso2.exr" -isovalue 0.5 2> "$dir/err.txt"; rc=$?
check "an isovalue outside the narrow band exits 2 and says so" '[ $rc -eq 2 ] && grep -q "outside the narrow band" "$dir/err.txt" && [ ! -e "$dir/iso2.exr" ]'
# Fog: lit from -light (towards the light, here +x), alpha from the transmittance.
"$BARCAST" render "$dir/fog.vdb" "$dir/fog.exr" -res 48x48 -translate 0,0,4 -light 1,0,0 -absorb 0.05 -scatter 0.5 -gain 0 -q --stats "$dir/fog.json"; rc=$?
cat > "$dir/fog.py" <<'PY'
import sys, OpenImageIO as oiio
img = oiio.ImageBuf(sys.argv[1])
px = lambda x, y: img.getpixel(x, y)
lit, dark, centre, corner = px(38, 24), px(9, 24), px(24, 24), px(0, 0)
ok = centre[3] > 0.9 and corner[3] == 0 and corner[0] == 0 and lit[0] > 3 * dark[0] and lit[0] > 0.05
sys.exit(0 if ok else 1)
PY
check "a fog volume renders, lit on the light's side, opaque at its centre, empty outside" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/fog.py" "$dir/fog.exr"'
check "fog stats report the fog pass" 'grep -q "\"shadow_cache_bytes\"" "$dir/fog.json" && grep -q "\"bars_culled\"" "$dir/fog.json"'
"$BARCAST" render "$dir/fog.vdb" "$dir/foggain.exr" -res 16x16 -translate 0,0,4 2> "$dir/err.txt"; rc=$?
check "fog at vdb_render's default -gain says the gain is not applied" '[ $rc -eq 0 ] && grep -q "gain 0.2 .*is not applied" "$dir/err.txt"'
"$BARCAST" render "$dir/fog.vdb" "$dir/fogbad.exr" -light 1,0 2> "$dir/err.txt"; rc=$?
check "a malformed -light exits 2 and writes nothing" '[ $rc -eq 2 ] && grep -q "expected X,Y,Z\[,R,G,B\]" "$dir/err.txt" && [ ! -e "$dir/fogbad.exr" ]'
"$BARCAST" render "$dir/fog.vdb" "$dir/fogbad.exr" -absorb -1 2> "$dir/err.txt"; rc=$?
check "negative -absorb exits 2" '[ $rc -eq 2 ] && grep -q "absorb" "$dir/err.txt" && [ ! -e "$dir/fogbad.exr" ]'
cat > "$dir/fogscene.json" <<JSON
{"camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40, "near": 1, "far": 8},
 "image": {"width": 40, "height": 40},
 "lights": [{"type": "directional", "direction": [-1, 0, 0]}],
 "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 0.4},
             {"type": "fog", "file": "fog.vdb", "scatter": 0.5, "absorb": [0.05, 0.1, 0.2], "transform": {"translate": [0, 0, 0.5]}}]}
JSON
"$BARCAST" render "$dir/fogscene.json" -o "$dir/fogscene.exr" -q; rc=$?
check "a scene with a sphere inside fog renders" '[ $rc -eq 0 ] && [ -s "$dir/fogscene.exr" ]'
sed 's/"type": "fog", "file": "fog.vdb"/"type": "fog", "file": "ball.vdb"/' "$dir/fogscene.json" > "$dir/fogls.json"
"$BARCAST" render "$dir/fogls.json" -o "$dir/fogls.exr" 2> "$dir/err.txt"; rc=$?
check "a level set used as fog is refused, naming the scene path" '[ $rc -eq 2 ] && grep -q "objects\[1\].file" "$dir/err.txt" && grep -q "is a level set" "$dir/err.txt" && [ ! -e "$dir/fogls.exr" ]'
"$BARCAST" render "$DATA/scenes/sphere.json" "$dir/j.exr" -translate 0,0,4 2> "$dir/err.txt"; rc=$?
check "vdb_render options on a JSON scene are refused" '[ $rc -eq 2 ] && grep -q "only for .vdb inputs" "$dir/err.txt"'
cat > "$dir/ls.json" <<JSON
{"camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40, "near": 1, "far": 8},
 "image": {"width": 48, "height": 48},
 "objects": [{"type": "difference", "children": [
   {"type": "levelset", "file": "ball.vdb", "grid": "ball"},
   {"type": "sphere", "center": [0, 0, 1], "radius": 0.5}]}]}
JSON
"$BARCAST" render "$dir/ls.json" -o "$dir/ls.exr" -q; rc=$?
check "a scene with a level set minus a sphere renders (file relative to the scene)" '[ $rc -eq 0 ] && [ -s "$dir/ls.exr" ]'
sed 's/ball.vdb/missing.vdb/' "$dir/ls.json" > "$dir/bad.json"
"$BARCAST" render "$dir/bad.json" -o "$dir/bad.exr" 2> "$dir/err.txt"; rc=$?
check "a missing .vdb in a scene names the scene path and the file" '[ $rc -eq 2 ] && grep -q "(root).objects\[0\].children\[0\].file" "$dir/err.txt" && grep -q "missing.vdb" "$dir/err.txt"'

# Fog with a colour grid and an emission grid from the same file (JSON names them).
/usr/bin/python3 - "$dir/fogc.vdb" <<'PY'
import sys, pyopenvdb as vdb
d = vdb.FloatGrid(0.0); d.name = "density"; d.gridClass = vdb.GridClass.FOG_VOLUME
d.fill((-10, -10, -10), (10, 10, 10), 1.0)
c = vdb.Vec3SGrid((0, 0, 0)); c.name = "Cd"; c.fill((-12, -12, -12), (12, 12, 12), (1, 0, 0))
e = vdb.FloatGrid(0.0); e.name = "heat"; e.fill((-12, -12, -12), (12, 12, 12), 1.0)
for g in (d, c, e): g.transform = vdb.createLinearTransform(voxelSize=0.05)
vdb.write(sys.argv[1], grids=[d, c, e])
PY
cat > "$dir/fogc.json" <<JSON
{"camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 30, "near": 1, "far": 8},
 "image": {"width": 16, "height": 16},
 "lights": [{"type": "directional", "direction": [0, 0, -1]}],
 "objects": [{"type": "fog", "file": "fogc.vdb", "grid": "density", "color_grid": "Cd", "emission_grid": "heat",
              "emission": [0, 0, 2], "absorb": 0.1, "scatter": 0.5}]}
JSON
"$BARCAST" render "$dir/fogc.json" -o "$dir/fogc.exr" -q; rc=$?
cat > "$dir/fogc.py" <<'PY'
import sys, OpenImageIO as oiio
r, g, b, a = oiio.ImageBuf(sys.argv[1]).getpixel(8, 8)[:4]
# Red scattered light (the tint removes green and blue), blue emission, no green at all.
sys.exit(0 if r > 0.05 and b > 0.05 and g == 0 and a > 0.9 else 1)
PY
check "fog colour and emission grids come from the same file" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/fogc.py" "$dir/fogc.exr"'
sed 's/"color_grid": "Cd"/"color_grid": "nosuch"/' "$dir/fogc.json" > "$dir/fogc_bad.json"
"$BARCAST" render "$dir/fogc_bad.json" -o "$dir/fogc_bad.exr" 2> "$dir/err.txt"; rc=$?
check "an unknown colour grid is an error naming it" '[ $rc -eq 2 ] && grep -q "nosuch" "$dir/err.txt" && [ ! -e "$dir/fogc_bad.exr" ]'

# The cloud scene in data/: fog over surfaces, from a .vdb next to the scene.
"$BARCAST" render "$DATA/scenes/cloud.json" -o "$dir/cloud.exr" --res 160x90 -q --stats "$dir/cloud.json"; rc=$?
cat > "$dir/cloud.py" <<'PY'
import sys, OpenImageIO as oiio
img = oiio.ImageBuf(sys.argv[1])
a = [img.getpixel(x, y)[3] for y in range(0, 90, 3) for x in range(0, 160, 3)]
# Some pixels only fog (translucent), some surfaces (opaque), the sky empty.
sys.exit(0 if any(0.05 < v < 0.95 for v in a) and any(v > 0.999 for v in a) and any(v == 0 for v in a) else 1)
PY
check "data/scenes/cloud.json renders fog over surfaces" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/cloud.py" "$dir/cloud.exr" && grep -q "\"peak_rss_mb\"" "$dir/cloud.json"'

# fidget .vm models: an orthographic view of [-1,1]^3, negative inside; errors name the line.
printf '# a sphere of radius 0.7\n_0 var-x\n_1 var-y\n_2 var-z\n_3 square _0\n_4 square _1\n_5 square _2\n_6 add _3 _4\n_7 add _6 _5\n_8 sqrt _7\n_9 const 0.7\n_a sub _8 _9\n' > "$dir/ball.vm"
"$BARCAST" render "$dir/ball.vm" -o "$dir/ball.exr" --res 128x128 --stats "$dir/ball.json" -q; rc=$?
# The disc of radius 0.7 covers pi 0.7^2 / 4 of the 128^2 pixels: 6,305.
check "a .vm model renders framed as [-1,1]^3" '[ $rc -eq 0 ] && /usr/bin/python3 -c "import json,sys; h=json.load(open(sys.argv[1]))[\"hit_pixels\"]; sys.exit(0 if abs(h - 6305) < 65 else 1)" "$dir/ball.json"'
printf '_0 var-x\n_1 frobnicate _0\n' > "$dir/bad.vm"
"$BARCAST" render "$dir/bad.vm" -o "$dir/bad_vm.png" 2> "$dir/err.txt"; rc=$?
check "a bad .vm exits 2 naming the line" '[ $rc -eq 2 ] && grep -q "bad.vm: line 2: unknown opcode" "$dir/err.txt" && [ ! -e "$dir/bad_vm.png" ]'
"$BARCAST" render "$DATA/scenes/hypertexture.json" -o "$dir/hyper.png" --res 160x90 -q; rc=$?
check "data/scenes/hypertexture.json renders" '[ $rc -eq 0 ] && [ -s "$dir/hyper.png" ]'

# barcast texture make|contour: tiled, MIP-mapped files for OIIO's TextureSystem; bad inputs exit 2 and write nothing.
"$BARCAST" texture make --help > "$dir/thelp.txt"
check "texture make --help lists every option" 'for o in --wrap --filter --tile --format --no-linearize --quiet; do grep -q -- "$o" "$dir/thelp.txt" || exit 1; done'
"$BARCAST" texture contour --help > "$dir/chelp.txt"
check "texture contour --help lists every option" 'for o in --threshold --invert --spread --resolution --channel --wrap --tile; do grep -q -- "$o" "$dir/chelp.txt" || exit 1; done'
"$BARCAST" texture make "$DATA/textures/checker.png" "$dir/checker.tx" --wrap periodic --tile 32 2> "$dir/err.txt"; rc=$?
cat > "$dir/tx.py" <<'PY'
import sys, OpenImageIO as oiio
inp = oiio.ImageInput.open(sys.argv[1])
spec = inp.spec()
levels = 0
while inp.seek_subimage(0, levels): levels += 1
inp.seek_subimage(0, 0)
pixels = inp.read_image(0, 0, 0, 3, oiio.FLOAT)
decode = lambda v: v / 12.92 if v <= 0.04045 else ((v + 0.055) / 1.055) ** 2.4
# checker.png: 512x512, its top-left square is sRGB (224, 200, 160), decoded to linear in 16 bits.
ok = levels == 10 and spec.tile_width == 32 and spec.get_string_attribute("wrapmodes") == "periodic,periodic"
ok &= str(spec.format) == "uint16" and all(abs(pixels[0][0][c] - decode(v / 255)) < 1e-4 for c, v in enumerate((224, 200, 160)))
sys.exit(0 if ok else 1)
PY
check "texture make writes a tiled 10-level .tx with its wrap modes, decoded to linear" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/tx.py" "$dir/checker.tx" && grep -q "10 MIP levels" "$dir/err.txt"'
"$BARCAST" texture contour "$DATA/textures/barcast_logo.png" "$dir/logo.exr" --resolution 256 --spread 4 -q; rc=$?
cat > "$dir/contour.py" <<'PY'
import sys, OpenImageIO as oiio
inp = oiio.ImageInput.open(sys.argv[1])
spec = inp.spec()
px = inp.read_image(0, 0, 0, 2, oiio.FLOAT)
cov = [p[0] for row in px for p in row]
dist = [p[1] for row in px for p in row]
ok = (spec.width, spec.height, tuple(spec.channelnames)) == (256, 64, ("coverage", "distance"))
ok &= spec.get_int_attribute("barcast:contour") == 1 and spec.get_float_attribute("barcast:spread") == 4.0
ok &= spec.get_string_attribute("barcast:source").endswith("barcast_logo.png")
# Text and ground both present; distances clamped to the spread, positive where fully inside.
ok &= min(cov) == 0 and max(cov) == 1 and min(dist) == -4 and 1 < max(dist) <= 4
ok &= all(d > 0 for c, d in zip(cov, dist) if c == 1) and all(d < 0 for c, d in zip(cov, dist) if c == 0)
sys.exit(0 if ok else 1)
PY
check "texture contour writes coverage, distance and its metadata" '[ $rc -eq 0 ] && /usr/bin/python3 "$dir/contour.py" "$dir/logo.exr"'
"$BARCAST" texture make "$dir/nothere.png" "$dir/nothere.tx" 2> "$dir/err.txt"; rc=$?
check "texture make of a missing file exits 2 naming it and writes nothing" '[ $rc -eq 2 ] && grep -q "nothere.png: no such file" "$dir/err.txt" && [ ! -e "$dir/nothere.tx" ]'
echo "not pixels" > "$dir/notes.png"
"$BARCAST" texture contour "$dir/notes.png" "$dir/notes.exr" 2> "$dir/err.txt"; rc=$?
check "texture contour of a non-image exits 2 naming it and writes nothing" '[ $rc -eq 2 ] && grep -q "notes.png: cannot read image" "$dir/err.txt" && [ ! -e "$dir/notes.exr" ]'
"$BARCAST" texture contour "$DATA/textures/barcast_logo.png" "$dir/nodir/logo.exr" 2> "$dir/err.txt"; rc=$?
check "texture contour into a missing directory exits 2 naming it" '[ $rc -eq 2 ] && grep -q "nodir/logo.exr: directory .* does not exist" "$dir/err.txt"'
"$BARCAST" texture make "$DATA/textures/checker.png" "$dir/bad.tx" --wrap repeat 2> "$dir/err.txt"; rc=$?
check "texture make with an unknown wrap mode exits 2 and writes nothing" '[ $rc -eq 2 ] && grep -q "wrap mode \"repeat\"" "$dir/err.txt" && [ ! -e "$dir/bad.tx" ]'
check "no texture temporaries left behind" '[ -z "$(ls -A "$dir" | grep -e "\.tmp-" -e "\.temp\.")" ]'

exit $fail
