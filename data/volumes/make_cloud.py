#!/usr/bin/python3
"""Writes cloud.vdb: a procedural cumulus for data/scenes/cloud.json (density 0..1, 96x48x64 voxels of
1/32 unit, background 0, values below 1e-3 pruned away). Deterministic; run with Debian's python3
(python3-openvdb, python3-numpy):  /usr/bin/python3 data/volumes/make_cloud.py data/volumes/cloud.vdb"""
import sys
import numpy as np
import pyopenvdb as vdb

voxel = 1.0 / 32
nx, ny, nz = 96, 48, 64
x, y, z = np.meshgrid((np.arange(nx) - nx / 2) * voxel, np.arange(ny) * voxel, (np.arange(nz) - nz / 2) * voxel, indexing="ij")
# Overlapping soft balls (the cumulus heaps), flattened at the base, roughened by a sum of sines.
blobs = [(-0.65, 0.35, 0.0, 0.42), (0.0, 0.5, 0.1, 0.55), (0.62, 0.38, -0.05, 0.45), (0.25, 0.75, -0.1, 0.35), (-0.3, 0.7, 0.15, 0.3)]
field = np.full_like(x, -1.0)
for cx, cy, cz, r in blobs:
    d = np.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) / r
    field = np.maximum(field, 1 - d)
rng = np.random.default_rng(7)
rough = np.zeros_like(x)
for octave in range(4):
    f = 4.0 * 2 ** octave
    k = rng.normal(size=3)
    k *= f / np.linalg.norm(k)
    rough += np.sin(k[0] * x + k[1] * y + k[2] * z + rng.uniform(0, 6.28)) / 2 ** octave
field = field + 0.2 * rough - 0.3 * np.exp(-y / 0.12)
density = np.clip(field * 4.0, 0.0, 1.0).astype(np.float32)

grid = vdb.FloatGrid(0.0)
grid.copyFromArray(density, ijk=(-nx // 2, 0, -nz // 2), tolerance=1e-3)
grid.transform = vdb.createLinearTransform(voxelSize=voxel)
grid.name = "density"
grid.gridClass = vdb.GridClass.FOG_VOLUME
vdb.write(sys.argv[1], grids=[grid])
