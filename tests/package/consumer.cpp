// Renders a sphere through the installed library and checks the centre pixel's depth.
#include <barcast/renderer.h>
#include <barcast/scene_json.h>

#include <cmath>
#include <cstdio>

int main() {
  nlohmann::json doc = nlohmann::json::parse(R"({"image": {"width": 9, "height": 9},
    "camera": {"type": "orthographic", "position": [0, 0, 1], "look_at": [0, 0, 0], "near": 0, "far": 2},
    "objects": [{"type": "sphere", "radius": 0.5}]})");
  barcast::FrameBuffer fb = barcast::render(barcast::parse_scene(doc, "inline"), {});
  double z = fb.z[fb.index(4, 4)];
  std::printf("centre depth %.6f\n", z);
  return std::fabs(z - 0.5) < 1e-3 ? 0 : 1;
}
