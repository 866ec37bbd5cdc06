#pragma once
/// What texture_make.cpp and contour_texture.cpp share: reading the input, checking options and
/// writing a MIP-mapped file atomically. Internal to the library (public headers keep OIIO out).
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <string>

namespace barcast::texture_detail {

/// "S,T" as OIIO's "wrapmodes" attribute holds it, from "MODE" or "S,T" with each of black, clamp,
/// periodic, mirror; throws barcast::Error otherwise.
std::string wrap_modes(const std::string& wrap);

/// Throws barcast::Error unless `tile` is a multiple of 16 from 16 to 1024.
void check_tile_size(int tile);

/// True for the outputs make_texture writes as OpenEXR (.exr), false for TIFF (.tx, .tif, .tiff);
/// throws barcast::Error naming `path` for any other extension or a missing directory.
bool check_texture_output(const std::string& path);

/// The first subimage of `path` read into memory (as `type`, or the file's own with TypeUnknown);
/// throws barcast::Error "PATH: ..." when it is missing or not an image OIIO reads.
OIIO::ImageBuf read_image(const std::string& path, OIIO::TypeDesc type = OIIO::TypeUnknown);

/// What write_mipmapped wrote, read back from the file's header.
struct WrittenTexture {
  OIIO::ImageSpec base;  // the base level
  int levels = 0;        // MIP levels
};

/// Writes `image` as a tiled MIP-mapped texture with ImageBufAlgo::make_texture(MakeTxTexture)
/// and `config` (format, tile size, metadata, maketx: controls), through an AtomicFile. Throws
/// barcast::Error naming `output`.
WrittenTexture write_mipmapped(const OIIO::ImageBuf& image, const std::string& output, const OIIO::ImageSpec& config);

}  // namespace barcast::texture_detail
