#!/usr/bin/python3
"""Generates the inputs of data/scenes/figure9.json and textures.json (committed; rerun to
regenerate them identically):

  planet.png       512x256 sRGB equirectangular map of an invented planet (oceans, land, ice
                   caps) from fixed-seed value noise: the ellipsoid's image texture.
  marble.vdb       grid "marble": a 40^3 float array (voxel 1/20, centred on the origin) of
                   turbulent marble veins in [0, 1]: the 3-D array texturing a freeform; grid
                   "paint": a 16^3 vec3 colour field (voxel 1/8), a rainbow swirl; grid "ls": a
                   level-set sphere of radius 0.7 (voxel 0.035) for the colour grid to paint.
  ../terrain/terrain_color.png
                   512x512 sRGB ground colours for data/scenes/terrain.json, painted from the
                   height grid data/terrain/terrain.png (grass low and flat, rock on slopes, snow
                   high, sand by the lake) with fixed-seed noise: "a height grid textured by
                   another image".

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


def write_srgb_png(rgb, path):
    """Scene-linear RGB (h, w, 3) encoded to 8-bit sRGB."""
    h, w, _ = rgb.shape
    rgb = np.clip(rgb, 0, None)
    srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)
    pixels = np.round(np.clip(srgb, 0, 1) * 255).astype(np.uint8)
    image = oiio.ImageBuf(oiio.ImageSpec(w, h, 3, "uint8"))
    image.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 3), pixels)
    image.specmod().attribute("png:compressionLevel", 9)
    if not image.write(path):
        sys.exit(f"{path}: {image.geterror()}")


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
    write_srgb_png(rgb, path)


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


def terrain_colours(heights_path, path):
    h16 = oiio.ImageBuf(heights_path).get_pixels(oiio.FLOAT)[:, :, 0]
    # Twice the height grid's resolution: bilinear heights plus noise for detail between samples.
    n = 2 * h16.shape[0]
    src = np.linspace(0, h16.shape[0] - 1, n)
    i0 = np.floor(src).astype(int)
    i1 = np.minimum(i0 + 1, h16.shape[0] - 1)
    f = src - i0
    rows = h16[i0] * (1 - f)[:, None] + h16[i1] * f[:, None]
    h = rows[:, i0] * (1 - f)[None, :] + rows[:, i1] * f[None, :]
    gz, gx = np.gradient(h * 1.6, 8 / n)
    slope = np.hypot(gx, gz)
    detail = fbm((n, n), 5) - 0.5
    grass = np.array([0.16, 0.28, 0.07])
    dry = np.array([0.38, 0.33, 0.16])
    rock = np.array([0.33, 0.30, 0.27])
    snow = np.array([0.9, 0.92, 0.95])
    sand = np.array([0.62, 0.55, 0.38])
    t = np.clip(h * 1.6 + 0.4 * detail, 0, 1)[..., None]
    rgb = (1 - t) * grass + t * dry
    rgb = np.where((slope > 0.9 + 0.6 * detail)[..., None], rock, rgb)
    rgb = np.where((h > 0.62 + 0.1 * detail - 0.05 * slope)[..., None], snow, rgb)
    rgb = np.where((h < 0.03 + 0.02 * detail)[..., None], sand, rgb)
    rgb *= (1 + 0.25 * detail)[..., None]
    write_srgb_png(rgb, path)


planet(os.path.join(HERE, "planet.png"))
grids(os.path.join(HERE, "marble.vdb"))
terrain_colours(os.path.join(HERE, "..", "terrain", "terrain.png"), os.path.join(HERE, "..", "terrain", "terrain_color.png"))
