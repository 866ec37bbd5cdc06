#!/usr/bin/python3
"""Generates the inputs of data/scenes/figure9.json and textures.json (committed; rerun to
regenerate them identically):

  planet.png       512x256 sRGB equirectangular map of an invented planet (oceans, land, ice
                   caps) from fixed-seed value noise: the ellipsoid's image texture.
  marble.vdb       grid "marble": a 40^3 float array (voxel 1/20, centred on the origin) of
                   turbulent marble veins in [0, 1]: the 3-D array texturing a freeform; grid
                   "paint": a 16^3 vec3 colour field (voxel 1/8), a rainbow swirl; grid "ls": a
                   level-set sphere of radius 0.7 (voxel 0.035) for the colour grid to paint.

Needs OpenImageIO's, OpenVDB's and numpy's Python modules: /usr/bin/python3 data/textures/make_scene_assets.py
"""
import os
import sys

import numpy as np
import OpenImageIO as oiio
import pyopenvdb as vdb

HERE = os.path.dirname(os.path.abspath(__file__))
rng = np.random.default_rng(20261212)


def value_noise(shape, cells, periodic_x):
    """Smooth noise on a grid of `cells` lattice cells per axis (cubic interpolation)."""
    lattice = rng.random(tuple(c + 1 for c in cells))
    if periodic_x:  # along the last axis (image columns): the map wraps around the globe
        lattice[..., -1] = lattice[..., 0]
    coords = [np.linspace(0, c, n, endpoint=False) for c, n in zip(cells, shape)]
    grids = np.meshgrid(*coords, indexing="ij")
    base = [np.floor(g).astype(int) for g in grids]
    frac = [g - b for g, b in zip(grids, base)]
    smooth = [f * f * (3 - 2 * f) for f in frac]
    out = np.zeros(shape)
    dims = len(shape)
    for corner in range(1 << dims):
        idx, w = [], np.ones(shape)
        for d in range(dims):
            bit = (corner >> d) & 1
            idx.append(np.minimum(base[d] + bit, cells[d]))
            w = w * (smooth[d] if bit else 1 - smooth[d])
        out += w * lattice[tuple(idx)]
    return out


def fbm(shape, octaves, periodic_x=False):
    total, amp, norm = np.zeros(shape), 1.0, 0.0
    for o in range(octaves):
        cells = tuple(max(2, int(4 * 2 ** o * (2 if d == 1 and len(shape) == 2 else 1))) for d in range(len(shape)))
        total += amp * value_noise(shape, cells, periodic_x)
        norm += amp
        amp *= 0.5
    return total / norm


def planet(path):
    h, w = 256, 512
    n = fbm((h, w), 6, periodic_x=True)
    lat = np.abs(np.linspace(1, -1, h))[:, None] * np.ones((1, w))
    land = n > 0.52
    ice = lat > 0.86 - 0.08 * n
    rgb = np.zeros((h, w, 3))
    depth = np.clip((0.52 - n) / 0.25, 0, 1)[..., None]
    rgb[:] = (1 - depth) * np.array([0.10, 0.35, 0.55]) + depth * np.array([0.02, 0.08, 0.25])
    height = np.clip((n - 0.52) / 0.2, 0, 1)[..., None]
    land_rgb = (1 - height) * np.array([0.25, 0.5, 0.15]) + height * np.array([0.55, 0.45, 0.3])
    rgb = np.where(land[..., None], land_rgb, rgb)
    rgb = np.where(ice[..., None], np.array([0.92, 0.95, 0.98]), rgb)
    srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)
    pixels = np.round(np.clip(srgb, 0, 1) * 255).astype(np.uint8)
    image = oiio.ImageBuf(oiio.ImageSpec(w, h, 3, "uint8"))
    image.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 3), pixels)
    image.specmod().attribute("png:compressionLevel", 9)
    if not image.write(path):
        sys.exit(f"{path}: {image.geterror()}")


def grids(path):
    n = 40
    turbulence = fbm((n, n, n), 4)
    x = (np.arange(n) - n / 2 + 0.5) / 20
    X = np.meshgrid(x, x, x, indexing="ij")
    # Thin dark veins where the turbulent phase crosses zero, light stone between.
    veins = np.abs(np.sin(5 * X[0] + 3 * X[1] + 9 * turbulence)) ** 0.4
    marble = vdb.FloatGrid()
    marble.name = "marble"
    marble.transform = vdb.createLinearTransform(voxelSize=1 / 20)
    marble.copyFromArray(veins.astype(np.float32), ijk=(-n // 2, -n // 2, -n // 2))
    m = 16
    c = (np.arange(m) - m / 2 + 0.5) / 8
    C = np.meshgrid(c, c, c, indexing="ij")
    angle = np.arctan2(C[2], C[0]) + 2.0 * C[1]
    paint = np.stack([0.5 + 0.45 * np.cos(angle), 0.5 + 0.45 * np.cos(angle - 2.1), 0.5 + 0.45 * np.cos(angle + 2.1)], -1)
    colour = vdb.Vec3SGrid()
    colour.name = "paint"
    colour.transform = vdb.createLinearTransform(voxelSize=1 / 8)
    colour.copyFromArray(paint.astype(np.float32), ijk=(-m // 2, -m // 2, -m // 2))
    ls = vdb.createLevelSetSphere(radius=0.7, voxelSize=0.035, halfWidth=3.0)
    ls.name = "ls"
    for g in (marble, colour, ls):
        g.saveFloatAsHalf = True
    vdb.write(path, grids=[marble, colour, ls])


planet(os.path.join(HERE, "planet.png"))
grids(os.path.join(HERE, "marble.vdb"))
