/// `barcast texture`: ahead-of-time textures for the renderer's texture system (MIP-mapped images
/// like maketx makes, and contour textures of text and logos).
#include <iostream>

#include "barcast/contour_texture.h"
#include "barcast/texture_make.h"
#include "commands.h"

namespace barcast::cli {

namespace {

struct MakeArgs {
  std::string input, output;
  TextureMakeOptions options;
  bool no_linearize = false, quiet = false;
};

struct ContourArgs {
  std::string input, output;
  ContourOptions options;
  bool quiet = false;
};

MakeArgs make_args;
ContourArgs contour_args;
CLI::App* texture_app = nullptr;
CLI::App* make_app = nullptr;
CLI::App* contour_app = nullptr;

int run_make() {
  MakeArgs& a = make_args;
  a.options.linearize = !a.no_linearize;
  TextureMakeReport report;
  make_texture(a.input, a.output, a.options, &report);
  if (!a.quiet)
    std::cerr << "barcast: " << a.output << ": " << report.width << "x" << report.height << ", " << report.levels
              << " MIP levels, " << report.data_type << (report.linearized ? ", decoded from sRGB to linear" : "") << "\n";
  return 0;
}

int run_contour() {
  const ContourArgs& a = contour_args;
  ContourReport report;
  make_contour_texture(a.input, a.output, a.options, &report);
  if (!a.quiet)
    std::cerr << "barcast: " << a.input << ": " << report.source_width << "x" << report.source_height << ", "
              << report.inside_pixels << " pixels inside by " << report.channel << "\n"
              << "barcast: " << a.output << ": contour texture " << report.width << "x" << report.height << ", "
              << report.levels << " MIP levels, spread " << a.options.spread << " texels\n";
  return 0;
}

}  // namespace

void add_texture_command(CLI::App& app) {
  texture_app = app.add_subcommand("texture", "Make textures for the renderer (tiled, MIP-mapped, as OpenImageIO's TextureSystem reads them)");
  texture_app->require_subcommand(1);
  MakeArgs& m = make_args;
  make_app = texture_app->add_subcommand(
      "make", "Any image OpenImageIO reads to a tiled, MIP-mapped texture, as maketx makes it (OIIO's make_texture)");
  make_app->add_option("input", m.input, "The image")->required();
  make_app->add_option("output", m.output, "The texture to write: .tx, .tif, .tiff (TIFF) or .exr (OpenEXR)")->required();
  make_app->add_option("--wrap", m.options.wrap,
                       "Lookups outside [0,1]: black (default), clamp, periodic or mirror, or S,T (e.g. periodic,clamp); "
                       "stored as the file's wrapmodes");
  make_app->add_option("--filter", m.options.mip_filter,
                       "Filter making each MIP level from the one above: box (default, 2x2 averages), triangle, gaussian, "
                       "lanczos3, ... (OpenImageIO's filter names)");
  make_app->add_option("--tile", m.options.tile_size, "Tile width and height in texels, a multiple of 16 (default 64)");
  make_app->add_option("--format", m.options.data_type,
                       "Stored sample type: uint8, uint16, half (.exr only) or float (default: the input's; uint16 (TIFF) "
                       "or half (.exr) for a linearised 8-bit input)");
  make_app->add_flag("--no-linearize", m.no_linearize,
                     "Keep values as stored: do not decode inputs tagged sRGB (PNG, JPEG, ...) to linear (for masks, "
                     "normal maps and other data)");
  make_app->add_flag("-q,--quiet", m.quiet, "No summary on stderr");

  ContourArgs& c = contour_args;
  contour_app = texture_app->add_subcommand(
      "contour", "A binary image (text, a logo) to a contour texture (.exr): coverage and signed distance to the edge, "
                 "MIP-mapped, for sharp edges at any magnification (see docs/textures.md)");
  contour_app->add_option("input", c.input, "The image; a pixel is inside where its channel is >= --threshold")->required();
  contour_app->add_option("output", c.output, "The contour texture to write (.exr)")->required();
  contour_app->add_option("--threshold", c.options.threshold, "Inside where the channel is >= this (default 0.5)");
  contour_app->add_flag("--invert", c.options.invert, "Swap inside and outside (dark shapes on a light ground)");
  contour_app->add_option("--spread", c.options.spread, "Distances are clamped to +-this many output texels (default 8)")
      ->check(CLI::PositiveNumber);
  contour_app->add_option("--resolution", c.options.resolution,
                          "Longer side of the output in texels, at most the input's (default: the input's size; smaller "
                          "box-averages the coverage and distance)")
      ->check(CLI::Range(1, 1 << 16));
  contour_app->add_option("--channel", c.options.channel,
                          "What decides inside: auto (default: alpha if present, else luminance), luminance, or a channel "
                          "name of the input (R, A, ...)");
  contour_app->add_option("--wrap", c.options.wrap, "Lookups outside [0,1], as for texture make (default clamp)");
  contour_app->add_option("--tile", c.options.tile_size, "Tile width and height in texels, a multiple of 16 (default 64)");
  contour_app->add_flag("-q,--quiet", c.quiet, "No summary on stderr");
}

bool texture_command_given() { return texture_app && *texture_app; }

int run_texture_command() {
  if (*make_app) return run_make();
  if (*contour_app) return run_contour();
  return 2;
}

}  // namespace barcast::cli
