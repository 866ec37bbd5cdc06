#!/usr/bin/python3
"""Writes terrain.png: a 256x256 16-bit greyscale height image for data/scenes/terrain.json (0 the
lowest, 65535 the highest point), checked by reading it back with OpenImageIO. Fractal relief
(spectral synthesis, amplitude ~ 1/f^2.1 per frequency, none above 32 cycles across) sharpened
into ridges, under a central massif, over a flat valley floor cut off at 0 (the lake bed);
deterministic. Run with Debian's python3 (python3-numpy, python3-openimageio):
  /usr/bin/python3 data/terrain/make_terrain.py data/terrain/terrain.png"""
import struct
import sys
import zlib

import numpy as np
import OpenImageIO as oiio

n = 256
rng = np.random.default_rng(11)
k = np.fft.fftfreq(n) * n
kx, kz = np.meshgrid(k, k)
f = np.hypot(kx, kz)
f[0, 0] = 1
spectrum = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) / f ** 2.1
spectrum[f > 32] = 0
spectrum[0, 0] = 0
noise = np.real(np.fft.ifft2(spectrum))
noise /= np.abs(noise).max()
# Ridges: 1 - |noise| folds the relief into sharp crests.
ridges = 1 - np.abs(noise)
x, z = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
massif = np.exp(-((x + 0.1) ** 2 + (z + 0.1) ** 2) / 0.5)
h = massif * (0.35 + 0.65 * ridges ** 3) + 0.12 * noise
# A flat valley floor (a quarter of the map): everything below the threshold is the lake bed.
h = np.maximum(h - np.quantile(h, 0.25), 0)
h /= h.max()
pixels = np.round(h * 65535).astype(np.uint16)



def write_png16(path, image):
    """A 16-bit greyscale PNG written directly: this OIIO's Python bindings (2.4.7) byte-swap 16-bit
    PNG samples on write (1 is stored as 256), its C++ writer does not."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    rows = b"".join(b"\0" + row.astype(">u2").tobytes() for row in image)
    header = struct.pack(">IIBBBBB", image.shape[1], image.shape[0], 16, 0, 0, 0, 0)
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b""))


write_png16(sys.argv[1], pixels)
back = oiio.ImageBuf(sys.argv[1]).get_pixels(oiio.UINT16)
assert back.shape[:2] == pixels.shape and (back[:, :, 0] == pixels).all(), "read back differs"
