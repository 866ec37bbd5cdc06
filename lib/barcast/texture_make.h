#pragma once
/// Ahead-of-time textures for the renderer's texture system (OpenImageIO's TextureSystem): tiled,
/// MIP-mapped files made like `maketx` does, through OIIO's ImageBufAlgo::make_texture.
#include <string>

namespace barcast {

struct TextureMakeOptions {
  /// How lookups outside [0,1] behave, written as the file's "wrapmodes" metadata that the
  /// TextureSystem reads: black, clamp, periodic or mirror, one mode for both directions or
  /// "S,T" (e.g. "periodic,clamp").
  std::string wrap = "black";
  /// The filter that makes each MIP level from the one above (any OIIO 2D filter name: box,
  /// triangle, gaussian, lanczos3, ...). box averages 2x2 texels, as maketx does by default.
  std::string mip_filter = "box";
  /// Tile width and height in texels: a multiple of 16 (TIFF requires it), 16 to 1024.
  int tile_size = 64;
  /// Stored sample type: uint8, uint16, half (.exr outputs only) or float; empty: the input's,
  /// except that a linearised input of 8 bits per sample is stored as uint16 (.tx/.tif) or half
  /// (.exr), since 8 bits of linear values band visibly in the darks.
  std::string data_type;
  /// Decode inputs that OIIO tags as sRGB (oiio:ColorSpace "sRGB": PNG, JPEG, ...) to linear, the
  /// renderer's working space; the TextureSystem applies no colour transform when it reads. Turn
  /// off for data (masks, normal maps, roughness) stored in such formats.
  bool linearize = true;
};

/// What make_texture wrote.
struct TextureMakeReport {
  int width = 0, height = 0;  // the base level
  int levels = 0;             // MIP levels, down to 1x1
  std::string data_type;      // as stored: uint8, uint16, half, float, ...
  bool linearized = false;    // the input was decoded from sRGB
};

/// Makes the texture `output` (.tx, .tif or .tiff: TIFF; .exr: OpenEXR) from any image OIIO reads.
/// Options are checked, and the output directory must exist, before the input is read. The file
/// is written to a hidden temporary in its directory and renamed into place only once complete
/// (AtomicFile), so a failure leaves no partial file and any old `output` untouched. Throws
/// barcast::Error naming the file at fault.
void make_texture(const std::string& input, const std::string& output, const TextureMakeOptions& options,
                  TextureMakeReport* report = nullptr);

}  // namespace barcast
