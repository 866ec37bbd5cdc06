#pragma once
#include <string>

#include "camera.h"
#include "frame_buffer.h"

namespace barcast {

/// How write_image turns scene-linear colour into display-referred pixels (ignored for .exr).
struct ImageWriteOptions {
  std::string ocio_config;         // path of an OCIO config; empty: $OCIO if set, else the config shipped in data/ocio
  std::string display;             // empty: the config's default display
  std::string view;                // empty: the display's default view
  float background[3] = {0, 0, 0}; // scene-linear colour display outputs are composited over
  /// EXR only: the camera, as the header attributes worldToCamera and worldToScreen (OIIO's
  /// "worldtocamera", "worldtoscreen") that compositors read. Row-vector (Imath) convention:
  /// p' = p * M, 16 floats row by row. Camera space looks down -z with y up; screen space is the
  /// image as [-1,1]^2 (y up) with depth -1 at the near plane and +1 at the far plane.
  bool has_camera = false;
  float world_to_camera[16] = {};
  float world_to_ndc[16] = {};
  /// Fills the camera attributes from a view.
  void set_camera(const View& view);
};

/// Writes `fb` to `path`, format chosen by extension (case-insensitive):
///  .exr: float channels R,G,B,A,Z,N.x,N.y,N.z,P.x,P.y,P.z,id, scene-linear premultiplied, no
///        colour transform, ZIP compression. (EXR stores channels sorted by name, so readers
///        such as OIIO may list them in a different order; they are found by name.)
///  .png/.tif/.tiff/.jpg/.jpeg: display-referred: premultiplied colour composited over
///        `opt.background`, converted with OpenColorIO from the config's scene_linear role to
///        (display, view), then quantised without dither to 8-bit (png/jpg) or 16-bit (tif) RGB.
/// The image is written to a hidden temporary in the same directory and renamed over `path`
/// only once complete, so readers never see a partial file and a failed write leaves any
/// existing `path` untouched. On any failure the temporary is removed and a barcast::Error is
/// thrown naming `path` and the reason. Safe to call concurrently for different paths.
void write_image(const FrameBuffer& fb, const std::string& path, const ImageWriteOptions& opt);

/// Throws the Error write_image would for an unsupported extension or a missing directory, so a
/// caller can refuse a bad output path before spending time on a render.
void check_image_path(const std::string& path);
/// The OCIO config path that write_image would use for `opt` (for --help / diagnostics):
/// opt.ocio_config, else $OCIO, else the first existing of $BARCAST_DATA_DIR/ocio/config.ocio,
/// <install data dir>/ocio/config.ocio, <source data dir>/ocio/config.ocio. Throws Error listing
/// the paths tried when none exists.
std::string resolve_ocio_config(const ImageWriteOptions& opt);

}  // namespace barcast
