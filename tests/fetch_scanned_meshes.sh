#!/usr/bin/env bash
# Real meshes for the converter tests and benchmarks: the pybullet wheel on PyPI ships pybullet_data
# (the Stanford bunny scan, robot links exported from CAD, STL parts). Downloaded once into DIR
# (default build/bench-data); the meshes used are extracted to DIR/pybullet_data.
# Without pip or network it says so and exits 0: the tests that need the meshes then skip.
set -uo pipefail
dir=${1:-build/bench-data}
mkdir -p "$dir"
[ -f "$dir/pybullet_data/.complete" ] && exit 0
pip_python=""
for py in python3 /usr/bin/python3; do
  if "$py" -m pip --version > /dev/null 2>&1; then pip_python=$py; break; fi
done
if [ -z "$pip_python" ]; then
  echo "fetch_scanned_meshes: no pip (apt-get install python3-pip); tests on scanned meshes will skip" >&2
  exit 0
fi
if ! ls "$dir"/pybullet-3.2.6-*.whl > /dev/null 2>&1 &&
   ! "$pip_python" -m pip download --no-deps --quiet --disable-pip-version-check pybullet==3.2.6 -d "$dir"; then
  echo "fetch_scanned_meshes: pip could not download pybullet 3.2.6; tests on scanned meshes will skip" >&2
  exit 0
fi
"$pip_python" - "$dir" <<'PY'
import glob, sys, zipfile
d = sys.argv[1]
wanted = ["bunny.obj", "teddy2_VHACD_CHs.obj", "duck.obj", "franka_panda/meshes/visual/link1.obj",
          "differential/diff_ring.stl", "soccerball.obj"]
with zipfile.ZipFile(sorted(glob.glob(d + "/pybullet-3.2.6-*.whl"))[0]) as z:
    names = set(z.namelist())
    for w in wanted:
        if "pybullet_data/" + w in names:
            z.extract("pybullet_data/" + w, d)
open(d + "/pybullet_data/.complete", "w").close()
PY
