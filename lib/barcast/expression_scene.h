#pragma once
/// A whole scene for one formula file, as `barcast render model.vm` renders it: fidget's and MPR's
/// models live in [-1,1]^3, so the view is theirs (orthographic, looking down -z at that cube).
#include <string>

#include "scene.h"

namespace barcast {

/// The fidget .vm model at `path` (negative inside, fidget's convention) framed as the benchmark
/// scenes are: orthographic view of [-1,1]^3 from +z, `width` x `height` (the cube's height fills
/// the image), tolerance 2/1024 of the cube, one directional light. Errors name the file and line.
Scene expression_file_scene(const std::string& path, int width = 1024, int height = 1024);

}  // namespace barcast
