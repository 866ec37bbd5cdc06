#!/usr/bin/python3
"""Generates the images in data/textures/ (committed; rerun to regenerate them identically).

  barcast_logo.png  512x128 grey, binary (0 or 255): the word "barcast" in DejaVu Sans Bold
                    (Debian's fonts-dejavu-core), rendered antialiased by OpenImageIO and then
                    thresholded at 0.5, the input for `barcast texture contour`.
  checker.png       512x512 RGB, 8x8 squares of 64 pixels in two sRGB colours, an input for
                    `barcast texture make` (its mid-tones show the sRGB decoding).

Needs OpenImageIO's and numpy's Python modules: /usr/bin/python3 data/textures/make_textures.py
"""
import os
import sys

import numpy as np
import OpenImageIO as oiio

HERE = os.path.dirname(os.path.abspath(__file__))


def write_uint8(pixels, path):
    height, width, channels = pixels.shape
    image = oiio.ImageBuf(oiio.ImageSpec(width, height, channels, "uint8"))
    image.set_pixels(oiio.ROI(0, width, 0, height, 0, 1, 0, channels), pixels)
    # No metadata that changes between runs, so regenerated files are identical.
    image.specmod().attribute("png:compressionLevel", 9)
    if not image.write(path):
        sys.exit(f"{path}: {image.geterror()}")


def logo():
    text = oiio.ImageBuf(oiio.ImageSpec(512, 128, 1, "float"))
    # Baseline at y = 100 and 104-pixel glyphs: "barcast" spans about 470 of the 512 pixels.
    if not oiio.ImageBufAlgo.render_text(text, 22, 100, "barcast", 104, "DejaVuSans-Bold", (1.0,)):
        sys.exit(f"cannot render the logo text (is fonts-dejavu-core installed?): {text.geterror()}")
    coverage = text.get_pixels(oiio.FLOAT)
    write_uint8(np.where(coverage >= 0.5, 255, 0).astype(np.uint8), os.path.join(HERE, "barcast_logo.png"))


def checker():
    y, x = np.indices((512, 512))
    light = (x // 64 + y // 64) % 2 == 0
    colours = np.array([[48, 64, 96], [224, 200, 160]], dtype=np.uint8)
    write_uint8(colours[light.astype(int)], os.path.join(HERE, "checker.png"))


if __name__ == "__main__":
    logo()
    checker()
