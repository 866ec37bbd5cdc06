#pragma once
/// Contour textures (signed distance stored in a texture and thresholded after filtering, Green,
/// Valve 2007): sharp edges of text and logos at any magnification from a small texture.
///
/// File format (OpenEXR, tiled, MIP-mapped down to 1x1 with 2x2 box averages, float):
///  - channel "coverage": 1 where the binary input is inside, 0 outside (box-averaged when the
///    output is smaller than the input, and in every MIP level);
///  - channel "distance": signed distance to the contour, positive inside, in texels of the base
///    level at every MIP level, clamped to [-spread, spread]. The contour is the boundary between
///    inside and outside pixels of the input (pixel edges, not centres);
///  - metadata: barcast:contour = 1 (int), barcast:spread = spread (float), barcast:source = the
///    input's path (string), and wrapmodes (default clamp,clamp: see ContourOptions::wrap).
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

namespace barcast {

struct ContourOptions {
  /// A pixel is inside when its chosen channel is >= threshold (values as stored, normalised to
  /// [0,1] for integer images; no colour decoding).
  double threshold = 0.5;
  /// Swap inside and outside (dark text on a light ground).
  bool invert = false;
  /// The distance is clamped to +-spread texels of the output's base level: the widest edge
  /// the renderer can draw soft, and how far a magnified lookup sees the edge coming.
  double spread = 8;
  /// The longer side of the output's base level in texels (the other side keeps the aspect
  /// ratio); 0: the input's size. Must not exceed the input's longer side.
  int resolution = 0;
  /// Which channel decides inside: "auto" (alpha if the input has one, else luminance),
  /// "luminance" (Rec.709 weights of the first three channels; the only channel of a grey image)
  /// or the name of one of the input's channels ("R", "A", ...).
  std::string channel = "auto";
  /// wrapmodes; clamp by default because a black lookup returns distance 0, which the renderer
  /// would draw as the edge itself all around the texture.
  std::string wrap = "clamp";
  /// Tile width and height (a multiple of 16 from 16 to 1024).
  int tile_size = 64;
};

/// What make_contour_texture wrote.
struct ContourReport {
  int source_width = 0, source_height = 0;
  int width = 0, height = 0;  // the base level
  int levels = 0;
  std::string channel;        // the channel used: a channel name, or "luminance"
  std::size_t inside_pixels = 0;
};

/// Makes the contour texture `output` (.exr: TIFF cannot hold the barcast: metadata) from any
/// image OIIO reads. The distance is computed exactly (Felzenszwalb-Huttenlocher) at the input's
/// resolution, box-downsampled with the coverage when --resolution is smaller, and scaled to
/// output texels. Written atomically like every output; throws barcast::Error naming the file at
/// fault (a missing or unreadable input, a missing output directory, bad options).
void make_contour_texture(const std::string& input, const std::string& output, const ContourOptions& options,
                          ContourReport* report = nullptr);

/// The exact Euclidean signed distance, in pixels, from each pixel centre of a width x height
/// mask (row by row, nonzero = inside) to the boundary between inside and outside pixels:
/// the distance to the nearest pixel centre of the other kind minus half a pixel, positive
/// inside. So the pixels on either side of a straight edge get +0.5 and -0.5 and the zero
/// crossing lies on the pixel edge. Without pixels of the other kind (a mask all one kind) every
/// pixel gets +-infinity. Linear time: Felzenszwalb and Huttenlocher's lower envelope of parabolas, along
/// columns then rows.
std::vector<float> signed_distance_to_contour(const std::vector<std::uint8_t>& inside, int width, int height);

/// The renderer's opacity for a contour texture lookup: `coverage` and `distance_texels` as
/// filtered from the two channels, `pixel_width_texels` the width of the pixel's footprint in
/// base-level texels (the larger of the footprint's two axes). With w = max(pixel_width, 1e-6):
///   sharp = smoothstep(-w/2, w/2, distance): an edge ramp one pixel wide centred on the zero
///           crossing, so magnified edges stay antialiased and sharp;
///   t     = clamp(pixel_width - 1, 0, 1);
///   alpha = (1 - t) * sharp + t * coverage,
/// i.e. the distance rule up to one texel per pixel, filtered coverage from two texels per pixel
/// (where the MIP-filtered distance no longer describes one edge), linear in between.
/// smoothstep(a, b, x) = s^2 (3 - 2 s) with s = clamp((x - a) / (b - a), 0, 1).
inline double contour_alpha(double coverage, double distance_texels, double pixel_width_texels) {
  const double w = std::max(pixel_width_texels, 1e-6);
  const double s = std::clamp((distance_texels + w / 2) / w, 0.0, 1.0);
  const double sharp = s * s * (3 - 2 * s);
  const double t = std::clamp(pixel_width_texels - 1, 0.0, 1.0);
  return (1 - t) * sharp + t * coverage;
}

}  // namespace barcast
