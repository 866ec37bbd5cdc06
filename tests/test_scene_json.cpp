// Scene files: every bad value is reported with the file and its JSON path, and good files give
// the scene they describe.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include <glm/geometric.hpp>

#include "barcast/camera.h"
#include "barcast/error.h"
#include "barcast/scene_json.h"

using nlohmann::json;

namespace {

json minimal() {
  return json::parse(R"({"objects": [{"type": "sphere", "radius": 1}]})");
}

std::string error_of(const json& doc) {
  try {
    barcast::parse_scene(doc, "scene.json");
  } catch (const barcast::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(SceneJson, ErrorsNameFileAndPath) {
  json d = minimal();
  d["objects"].push_back({{"type", "sphere"}, {"radius", -2}});
  d["objects"].push_back({{"type", "sphere"}, {"radius", 1}});
  d["objects"].push_back({{"type", "sphere"}, {"radius", 1}});
  d["objects"][3]["radius"] = "big";
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[1].radius: expected a positive number");
  d["objects"][1]["radius"] = 1;
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[3].radius: expected a positive number");
}

TEST(SceneJson, NestedPathsAndUnknownFields) {
  json d = json::parse(R"({"objects": [{"type": "difference", "children": [
      {"type": "sphere", "radius": 1}, {"type": "cylinder", "radius": 0.5, "hieght": 2}]}]})");
  std::string e = error_of(d);
  EXPECT_NE(e.find("scene.json: (root).objects[0].children[1].hieght: unknown field"), std::string::npos) << e;
  d = json::parse(R"({"objects": [{"type": "spere", "radius": 1}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[0].type: unknown object type \"spere\"");
  d = json::parse(R"({"objects": [{"type": "sphere", "radius": 1, "material": "gold"}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[0].material: unknown material \"gold\"");
  d = json::parse(R"({"objects": [{"type": "difference", "children": [{"type": "sphere", "radius": 1}]}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[0].children: expected at least 2 elements");
  d = json::parse(R"({"camera": {"type": "perspective", "near": 5, "far": 1}, "objects": [{"type": "sphere", "radius": 1}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).camera: \"far\" must be greater than \"near\"");
  d = json::parse(R"({"barcast": 2, "objects": [{"type": "sphere", "radius": 1}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).barcast: unsupported format version 2 (this barcast reads 1)");
  d = json::parse(R"({"objects": []})");
  EXPECT_EQ(error_of(d), "scene.json: (root).objects: expected at least 1 elements");
  d = json::parse(R"({"objects": [{"type": "polynomial", "terms": [[1, 2, 0]]}]})");
  EXPECT_NE(error_of(d).find("(root).objects[0].terms[0]: expected [coefficient, i, j, k]"), std::string::npos);
  d = json::parse(R"({"objects": [{"type": "freeform", "base": {"type": "cylinder", "radius": 1, "height": 2}, "perturbations": []}]})");
  EXPECT_NE(error_of(d).find("(root).objects[0].base: expected a single quadric"), std::string::npos) << error_of(d);
}

TEST(SceneJson, IdsAreUnique) {
  json d = json::parse(R"({"objects": [{"type": "sphere", "radius": 1, "id": 2}, {"type": "sphere", "radius": 1}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[1]: its default id 2 is the id of (root).objects[0]; give it an id of its own");
  d = json::parse(R"({"objects": [{"type": "union", "children": [{"type": "sphere", "radius": 1, "id": 5},
                                                                  {"type": "sphere", "radius": 1, "id": 5}]}]})");
  EXPECT_EQ(error_of(d), "scene.json: (root).objects[0].children[1].id: 5 is already the id of (root).objects[0].children[0]");
  d = json::parse(R"({"objects": [{"type": "sphere", "radius": 1, "id": 3}, {"type": "sphere", "radius": 1}]})");
  EXPECT_EQ(error_of(d), "");  // default 2 is free
}

TEST(SceneJson, FileErrors) {
  EXPECT_THROW(barcast::load_scene("/nonexistent/scene.json"), barcast::Error);
  std::string path = ::testing::TempDir() + "/broken.json";
  std::ofstream(path) << "{\n  \"objects\": [\n    {\"type\": \"sphere\",, }\n]}";
  try {
    barcast::load_scene(path);
    FAIL() << "no error";
  } catch (const barcast::Error& e) {
    std::string m = e.what();
    EXPECT_EQ(m.rfind(path + ": parse error at line 3", 0), 0u) << m;
  }
}

TEST(SceneJson, DefaultsIdsAndMaterials) {
  json d = json::parse(R"({
    "image": {"width": 320, "height": 200},
    "materials": {"red": {"color": [1, 0, 0], "specular": 0}},
    "objects": [{"type": "sphere", "radius": 1, "material": "red"},
                {"type": "union", "id": 7, "children": [{"type": "sphere", "radius": 1, "center": [3, 0, 0]}]}]})");
  barcast::Scene s = barcast::parse_scene(d, "x");
  EXPECT_EQ(s.width, 320);
  EXPECT_EQ(s.height, 200);
  ASSERT_EQ(s.materials.size(), 2u);
  EXPECT_EQ(s.materials[1].color.r, 1.0);
  ASSERT_EQ(s.root.children.size(), 2u);
  EXPECT_EQ(s.root.children[0].id, 1);  // index + 1 by default
  EXPECT_EQ(s.root.children[0].material, 1);
  EXPECT_EQ(s.root.children[1].id, 7);
  EXPECT_EQ(s.lights.size(), 1u);  // a default light when none is given
}

TEST(SceneJson, FocalAndAperture) {
  // 50 mm on a 36 mm wide back at 3:2 gives a 24 mm tall frame: vertical fov 2 atan(12/50).
  json d = json::parse(R"({"image": {"width": 300, "height": 200},
    "camera": {"focal": 50, "aperture": 36}, "objects": [{"type": "sphere", "radius": 1}]})");
  barcast::Scene s = barcast::parse_scene(d, "x");
  barcast::View v(s.camera, s.width, s.height);
  // The top edge of the frame is 12 mm above the axis on a 50 mm lens.
  glm::dvec3 top = v.to_world(0, 1, -1) - s.camera.position, centre = v.to_world(0, 0, -1) - s.camera.position;
  EXPECT_NEAR(std::atan2(glm::length(glm::cross(top, centre)), glm::dot(top, centre)), std::atan(12.0 / 50), 1e-9);
  // Rendered at another aspect (--res), the horizontal aperture still spans the width.
  barcast::View wide(s.camera, 400, 100);
  glm::dvec3 right = wide.to_world(1, 0, -1) - s.camera.position;
  EXPECT_NEAR(std::atan2(glm::length(glm::cross(right, centre)), glm::dot(right, centre)), std::atan(18.0 / 50), 1e-9);
  d["camera"].erase("focal");
  EXPECT_NE(error_of(d).find("(root).camera.aperture: needs \"focal\""), std::string::npos) << error_of(d);
}

TEST(SceneJson, ShippedScenesLoad) {
  for (const char* name : {"sphere", "tanglecube", "spheres1000", "showcase"}) {
    std::string path = std::string(BARCAST_SOURCE_DATA_DIR) + "/scenes/" + name + ".json";
    EXPECT_NO_THROW(barcast::load_scene(path)) << path;
  }
}
