// Textures as objects, end to end through the renderer: contour edges stay sharp at any
// magnification, grid textures read the grid at the hit, chains, opacity and emission textures,
// object textures, and every kind of bad reference fails with the JSON path named.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include "barcast/contour_texture.h"
#include "barcast/error.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "barcast/texture_make.h"
#include "temp_dir.h"

using nlohmann::json;

namespace {

barcast::FrameBuffer render(const json& doc, int threads = 2, barcast::RenderStats* st = nullptr) {
  barcast::RenderOptions o;
  o.threads = threads;
  return barcast::render(barcast::parse_scene(doc, "test.json"), o, st);
}

/// A grid of 0.1 voxels named `name` holding value(i, j, k) at every voxel of [-half, half]^3 (a
/// linear field, which trilinear interpolation reproduces exactly).
template <class GridT, class Value>
typename GridT::Ptr voxel_field(const std::string& name, int half, Value value) {
  auto grid = GridT::create(typename GridT::ValueType(0));
  grid->setName(name);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
  auto acc = grid->getAccessor();
  for (int i = -half; i <= half; ++i)
    for (int j = -half; j <= half; ++j)
      for (int k = -half; k <= half; ++k) acc.setValue({i, j, k}, value(i, j, k));
  return grid;
}

// A material whose shaded colour is exactly its colour (ambient only, under white ambient light),
// so pixels read back the texture.
json flat(const json& textures) {
  return {{"ambient", 1}, {"diffuse", 0}, {"specular", 0}, {"textures", textures}};
}

// An orthographic view of the plane z = 0, `height` world units tall, looking down -z.
json plane_scene(double height, int pixels, const json& textures, const json& binding, double cx = 0, double cy = 0) {
  return {{"image", {{"width", pixels}, {"height", pixels}}},
          {"camera", {{"type", "orthographic"}, {"position", {cx, cy, 1}}, {"look_at", {cx, cy, 0}}, {"height", height},
                      {"near", 0.5}, {"far", 2}}},
          {"ambient_light", {1, 1, 1}},
          {"textures", textures},
          {"materials", {{"flat", flat(binding)}}},
          {"lights", json::array()},
          {"objects", {{{"type", "half_space"}, {"normal", {0, 0, 1}}, {"material", "flat"}}}}};
}

// A binary image of a vertical edge: the left `inside` columns are white.
std::string edge_image(const barcast::testing::TempDir& dir, int size, int inside) {
  OIIO::ImageBuf b(OIIO::ImageSpec(size, size, 1, OIIO::TypeDesc::UINT8));
  OIIO::ImageBufAlgo::fill(b, {1.0f}, OIIO::ROI(0, inside, 0, size, 0, 1, 0, 1));
  const std::string path = (dir.path / "edge.png").string();
  EXPECT_TRUE(b.write(path));
  return path;
}

// Width in pixels of the 10%-90% ramp of `row` (falling from 1 to 0; the usual edge-width
// measure), by linear interpolation of the crossings.
double ramp_width(const std::vector<double>& row) {
  auto crossing = [&](double level) {
    for (size_t i = 1; i < row.size(); ++i)
      if (row[i - 1] >= level && row[i] < level) return double(i - 1) + (row[i - 1] - level) / (row[i - 1] - row[i]);
    return std::nan("");
  };
  return crossing(0.1) - crossing(0.9);
}

std::vector<double> middle_row(const barcast::FrameBuffer& fb) {
  std::vector<double> row;
  for (int i = 0; i < fb.width; ++i) row.push_back(fb.r[fb.index(i, fb.height / 2)]);
  return row;
}

// Two renders of what should be one surface: depths within 3e-4 and normals within 2.6 degrees
// wherever both hit (each failure reported), and how many pixels hit in both or in one only.
struct SameSurface {
  int both = 0, differ = 0;
};
SameSurface compare_surfaces(const barcast::FrameBuffer& a, const barcast::FrameBuffer& b) {
  SameSurface r;
  for (size_t k = 0; k < a.z.size(); ++k) {
    const bool ha = std::isfinite(a.z[k]), hb = std::isfinite(b.z[k]);
    if (ha != hb) ++r.differ;
    if (!ha || !hb) continue;
    ++r.both;
    EXPECT_NEAR(a.z[k], b.z[k], 3e-4) << k;
    EXPECT_GT(a.nx[k] * b.nx[k] + a.ny[k] * b.ny[k] + a.nz[k] * b.nz[k], 0.999) << k;
  }
  return r;
}

}  // namespace

// The check: contour width in pixels at several magnifications stays within 1-2 pixels,
// while the same edge as a plain (bilinear-magnified) image widens with the magnification.
TEST(Textures, ContourEdgesStaySharpAtEveryMagnification) {
  barcast::testing::TempDir dir;
  const int texels = 64;
  const std::string png = edge_image(dir, texels, 29);
  const std::string exr = (dir.path / "edge.exr").string();
  barcast::make_contour_texture(png, exr, barcast::ContourOptions{});
  // The texture covers [0,1]^2 of the plane; the edge is at u = 29/64.
  const double edge_u = 29.0 / texels;
  for (double pixels_per_texel : {0.5, 1.0, 4.0, 16.0, 64.0}) {
    const int pixels = 64;
    const double height = pixels / pixels_per_texel / texels;  // world units in view
    json textures = {{"c", {{"type", "contour"}, {"file", exr}, {"mapping", {{"type", "planar"}}}}},
                     {"img", {{"type", "image"}, {"file", png}, {"filter", "trilinear"}, {"colorspace", "linear"},
                              {"wrap", "clamp"}, {"mapping", {{"type", "planar"}}}}}};
    // Centre the view on the edge, a third of a pixel off so the ramp is not symmetric about a pixel.
    const double cx = edge_u + height / pixels / 3;
    const double contour = ramp_width(middle_row(render(plane_scene(height, pixels, textures, {{"color", "c"}}, cx, 0.5))));
    const double image = ramp_width(middle_row(render(plane_scene(height, pixels, textures, {{"color", "img"}}, cx, 0.5))));
    SCOPED_TRACE("pixels per texel " + std::to_string(pixels_per_texel));
    std::printf("pixels per texel %5.1f: edge width %.2f px (contour), %.2f px (image, trilinear)\n", pixels_per_texel,
                contour, image);
    EXPECT_GE(contour, 1.0);  // antialiased: a hard step between two pixels measures 0.8
    EXPECT_LE(contour, 2.0);
    if (pixels_per_texel >= 16) EXPECT_GT(image, 4 * contour);  // what the contour texture is for
  }
}

// A vec3 grid holding the linear field p + 2 is reproduced exactly by trilinear interpolation:
// the colour at every hit of a VDB level set is its position (+2), read from the P AOV.
TEST(Textures, Vec3GridColoursALevelSet) {
  openvdb::initialize();
  barcast::testing::TempDir dir;
  auto ls = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(0.8f, openvdb::Vec3f(0), 0.05f);
  ls->setName("ls");
  auto colour = voxel_field<openvdb::Vec3SGrid>(
      "rgb", 12, [](int i, int j, int k) { return openvdb::Vec3s(0.1f * i + 2, 0.1f * j + 2, 0.1f * k + 2); });
  const std::string vdb = (dir.path / "ls.vdb").string();
  openvdb::io::File(vdb).write({ls, colour});
  json doc = {{"image", {{"width", 48}, {"height", 48}}},
              {"camera", {{"position", {0.3, 0.4, 4}}, {"look_at", {0, 0, 0}}, {"fov", 30}}},
              {"ambient_light", {1, 1, 1}},
              {"textures", {{"rgb", {{"type", "grid"}, {"file", vdb}, {"grid", "rgb"}}}}},
              {"materials", {{"flat", flat({{"color", "rgb"}})}}},
              {"lights", json::array()},
              {"objects", {{{"type", "levelset"}, {"file", vdb}, {"grid", "ls"}, {"material", "flat"}}}}};
  barcast::FrameBuffer fb = render(doc);
  int hits = 0;
  for (size_t k = 0; k < fb.r.size(); ++k) {
    if (fb.a[k] == 0) continue;
    ++hits;
    EXPECT_NEAR(fb.r[k], fb.px[k] + 2, 1e-4);
    EXPECT_NEAR(fb.g[k], fb.py[k] + 2, 1e-4);
    EXPECT_NEAR(fb.b[k], fb.pz[k] + 2, 1e-4);
  }
  EXPECT_GT(hits, 500);
}

// A float grid sets a freeform's opacity: each pixel's alpha (nothing behind) is the density at
// its hit, and the surface behind shows through in proportion.
TEST(Textures, DensityGridModulatesOpacity) {
  openvdb::initialize();
  barcast::testing::TempDir dir;
  // Opacity varies with x from 0.2 to 0.8 across the sphere: linear, so trilinear reproduces it.
  auto density = voxel_field<openvdb::FloatGrid>("density", 12, [](int i, int, int) { return float(0.5 + 0.025 * i); });
  const std::string vdb = (dir.path / "d.vdb").string();
  openvdb::io::File(vdb).write({density});
  json doc = {{"image", {{"width", 32}, {"height", 32}}},
              {"camera", {{"type", "orthographic"}, {"position", {0, 0, 4}}, {"look_at", {0, 0, 0}}, {"height", 2}}},
              {"textures", {{"d", {{"type", "grid"}, {"file", vdb}}}}},
              {"materials", {{"glass", {{"textures", {{"opacity", "d"}}}}}}},
              {"objects",
               {{{"type", "freeform"},
                 {"base", {{"type", "sphere"}, {"radius", 0.8}}},
                 {"perturbations", {{{"weight", 0.0}, {"support", {{"type", "sphere"}, {"radius", 0.3}}}}}},
                 {"material", "glass"}}}}};
  barcast::FrameBuffer fb = render(doc);
  int checked = 0;
  for (size_t k = 0; k < fb.a.size(); ++k) {
    if (fb.a[k] == 0) continue;
    // The front surface's opacity a, then the back surface's (same x) behind it: 1 - (1-a)^2.
    const double a = 0.5 + 0.25 * fb.px[k];
    EXPECT_NEAR(fb.a[k], 1 - (1 - a) * (1 - a), 2e-3);
    ++checked;
  }
  EXPECT_GT(checked, 300);
}

// Chains: a texture's own input textured. A constant formula (0.5) tints an image; an object
// texture (a sphere in T space) picks inside/outside colours, its inside colour another texture.
TEST(Textures, ChainsAndObjectTextures) {
  barcast::testing::TempDir dir;
  OIIO::ImageBuf white(OIIO::ImageSpec(8, 8, 3, OIIO::TypeDesc::FLOAT));
  OIIO::ImageBufAlgo::fill(white, {0.8f, 0.6f, 0.4f});
  const std::string img = (dir.path / "white.exr").string();
  ASSERT_TRUE(white.write(img));
  json textures = {
      {"img", {{"type", "image"}, {"file", img}, {"tint", "half"}}},
      {"half", {{"type", "expression"}, {"formula", "0.5"}, {"ramp", {{0, {0, 0, 0}}, {1, {1, 1, 1}}}}}},
      {"spot", {{"type", "object"}, {"object", {{"type", "sphere"}, {"center", {0.5, 0.5, 0}}, {"radius", 0.2}}},
                {"inside", "img"}, {"outside", {0, 0, 1}}}}};
  barcast::RenderStats st;
  barcast::FrameBuffer fb = render(plane_scene(1, 32, textures, {{"color", "spot"}}, 0.5, 0.5), 2, &st);
  // Only the side that shows is looked up: the image inside the spot (an eighth of the frame, with
  // its edge pixels), not under every pixel.
  EXPECT_GT(st.textures.lookups, 1024u / 16);
  EXPECT_LT(st.textures.lookups, 1024u / 5);
  const size_t centre = fb.index(16, 16), corner = fb.index(1, 1);
  EXPECT_NEAR(fb.r[centre], 0.4, 1e-4);
  EXPECT_NEAR(fb.g[centre], 0.3, 1e-4);
  EXPECT_NEAR(fb.b[centre], 0.2, 1e-4);
  EXPECT_NEAR(fb.r[corner], 0, 1e-6);
  EXPECT_NEAR(fb.b[corner], 1, 1e-6);
}

// Emission adds unlit colour; scale and offset map a texture's scalar to a property.
TEST(Textures, EmissionAndScaledBindings) {
  json textures = {{"x", {{"type", "expression"}, {"formula", "x"}}}};
  json doc = plane_scene(2, 16, textures, json::object());
  doc["materials"]["flat"] = {{"ambient", 0}, {"diffuse", 0}, {"specular", 0}, {"color", {1, 1, 1}},
                              {"textures", {{"emission", {{"texture", "x"}, {"scale", 2}, {"offset", 1}}}}}};
  barcast::FrameBuffer fb = render(doc);
  for (int i : {3, 8, 12}) {
    const size_t k = fb.index(i, 8);
    // The emission is 1 + 2x clamped at 0 (colours are never negative).
    EXPECT_NEAR(fb.r[k], std::max(0.0, 1 + 2 * double(fb.px[k])), 1e-6) << i;
  }
}

TEST(Textures, SameImageForAnyThreadCount) {
  barcast::testing::TempDir dir;
  const std::string png = edge_image(dir, 32, 11);
  json textures = {{"img", {{"type", "image"}, {"file", png}, {"mapping", {{"type", "triplanar"}}}}},
                   {"n", {{"type", "expression"}, {"formula", "noise(9*x, 9*y, 9*z)"}, {"tint", "img"}}}};
  json doc = {{"image", {{"width", 64}, {"height", 48}}},
              {"textures", textures},
              {"materials", {{"m", {{"textures", {{"color", "n"}, {"specular", "img"}}}}}}},
              {"objects", {{{"type", "sphere"}, {"radius", 1}, {"material", "m"}}}}};
  barcast::FrameBuffer a = render(doc, 1), b = render(doc, 2);
  EXPECT_EQ(a.r, b.r);
  EXPECT_EQ(a.g, b.g);
  EXPECT_EQ(a.b, b.b);
}

// Bad references fail at load with the JSON path; missing files name the file.
TEST(Textures, BadReferencesAndFilesAreErrors) {
  barcast::testing::TempDir dir;
  const std::string png = edge_image(dir, 16, 5);
  auto error_of = [](const json& doc) -> std::string {
    try {
      barcast::RenderOptions o;
      barcast::render(barcast::parse_scene(doc, "scene.json"), o);
    } catch (const barcast::Error& e) {
      return e.what();
    }
    return "";
  };
  auto scene = [&](const json& textures, const json& binding) { return plane_scene(1, 4, textures, binding); };
  const json img = {{"type", "image"}, {"file", png}};
  EXPECT_NE(error_of(scene({{"a", img}}, {{"color", "nope"}})).find("textures.color: unknown texture \"nope\""),
            std::string::npos);
  EXPECT_NE(error_of(scene({{"a", img}}, {{"colour", "a"}})).find("unknown property"), std::string::npos);
  const std::string cycle =
      error_of(scene({{"a", {{"type", "image"}, {"file", png}, {"tint", "b"}}},
                      {"b", {{"type", "expression"}, {"formula", "x"}, {"inside", "a"}}}},
                     {{"color", "a"}}));
  EXPECT_NE(cycle.find("reference cycle: a -> b -> a"), std::string::npos) << cycle;
  const std::string missing = error_of(scene({{"a", {{"type", "image"}, {"file", "/no/such.png"}}}}, {{"color", "a"}}));
  EXPECT_NE(missing.find("/no/such.png"), std::string::npos) << missing;
  EXPECT_NE(missing.find("textures.a.file"), std::string::npos) << missing;
  // A plain image is not a contour texture: named at render time, before anything is drawn.
  const std::string not_contour = error_of(scene({{"a", {{"type", "contour"}, {"file", png}}}}, {{"color", "a"}}));
  EXPECT_NE(not_contour.find("not a contour texture"), std::string::npos) << not_contour;
  const std::string bad_vdb = error_of(scene({{"a", {{"type", "grid"}, {"file", png}}}}, {{"color", "a"}}));
  EXPECT_NE(bad_vdb.find(png), std::string::npos) << bad_vdb;
  const std::string shaded = error_of(scene(
      {{"a", {{"type", "object"}, {"object", {{"type", "union"}, {"children", {{{"type", "sphere"}, {"radius", 1}, {"id", 3}}}}}}}}},
      {{"color", "a"}}));
  EXPECT_NE(shaded.find("textures.a.object.children[0].id: has no effect in a texture's object"), std::string::npos)
      << shaded;
  const std::string bad_mapping =
      error_of(scene({{"a", {{"type", "image"}, {"file", png}, {"mapping", {{"type", "cubic"}}}}}}, {{"color", "a"}}));
  EXPECT_NE(bad_mapping.find("textures.a.mapping.type"), std::string::npos) << bad_mapping;
}

// The shipped texture scenes load and render, and their textures change what is seen: each
// textured material's pixels differ from the same scene with its bindings cleared.
TEST(Textures, ShippedScenesRenderTextured) {
  for (const char* name : {"figure9", "textures"}) {
    const std::string path = std::string(BARCAST_SOURCE_DATA_DIR) + "/scenes/" + name + ".json";
    barcast::Scene s = barcast::load_scene(path);
    s.width = 160, s.height = 90;
    barcast::RenderOptions o;
    barcast::RenderStats st;
    const barcast::FrameBuffer textured = barcast::render(s, o, &st);
    for (barcast::Material& m : s.materials) m.textures = {};
    const barcast::FrameBuffer plain = barcast::render(s, o);
    size_t differ = 0;
    for (size_t k = 0; k < textured.r.size(); ++k) differ += textured.r[k] != plain.r[k] || textured.g[k] != plain.g[k];
    EXPECT_GT(differ, textured.r.size() / 10) << path;
    EXPECT_GT(st.textures.lookups, 0u) << path;
  }
}

// Displacement: a sphere displaced by a noise texture is the surface of F + a T. The same
// function written as one formula (the sphere's quadric is r^2 - |p|^2) is the reference: the same
// pixels hit, depths within the tolerance, normals alike.
TEST(Textures, DisplacementMatchesTheFormulaItAdds) {
  auto scene = [](const json& object) {
    return json{{"image", {{"width", 96}, {"height", 96}}},
                {"tolerance", 1e-4},
                {"camera", {{"type", "orthographic"}, {"position", {0, 0, 3}}, {"look_at", {0, 0, 0}}, {"height", 2.4},
                            {"near", 1}, {"far", 5}}},
                {"textures", {{"bumps", {{"type", "expression"}, {"formula", "noise(5*x, 5*y, 5*z)"},
                                         {"mapping", {{"type", "linear"}, {"transform", {{"scale", 0.8}}}}}}}}},
                {"objects", {object}}};
  };
  const json displaced = {{"type", "sphere"}, {"radius", 0.9}, {"transform", {{"translate", {0.1, 0, 0}}}},
                          {"displace", {{"texture", "bumps"}, {"amplitude", 0.3}}}};
  const json formula = {{"type", "expression"}, {"transform", {{"translate", {0.1, 0, 0}}}},
                        {"formula", "0.81 - x^2 - y^2 - z^2 + 0.3 * noise(5*x/0.8, 5*y/0.8, 5*z/0.8)"}};
  const SameSurface same = compare_surfaces(render(scene(displaced)), render(scene(formula)));
  EXPECT_GT(same.both, 3000);
  EXPECT_LE(same.differ, 3);  // silhouette pixels the tolerance itself decides
  // Only expression and float grid textures can displace (their bounds keep bar tests conservative).
  json bad = scene(displaced);
  bad["textures"]["img"] = {{"type", "object"}, {"object", {{"type", "sphere"}, {"radius", 1}}}};
  bad["objects"][0]["displace"]["texture"] = "img";
  try {
    barcast::parse_scene(bad, "scene.json");
    ADD_FAILURE() << "accepted an object texture as a displacement";
  } catch (const barcast::Error& e) {
    EXPECT_NE(std::string(e.what()).find("objects[0].displace.texture: a displacement needs an expression or float grid texture"),
              std::string::npos)
        << e.what();
  }
}

// A float grid displaces too, bounded by its tree: a grid holding the linear field x (trilinear
// reproduces it exactly) displaces a sphere into the surface of r^2 - |p|^2 + a x.
TEST(Textures, GridDisplacementMatchesTheFieldItAdds) {
  openvdb::initialize();
  barcast::testing::TempDir dir;
  auto field = voxel_field<openvdb::FloatGrid>("x", 16, [](int i, int, int) { return float(0.1 * i); });
  const std::string vdb = (dir.path / "x.vdb").string();
  openvdb::io::File(vdb).write({field});
  auto scene = [&](const json& object) {
    return json{{"image", {{"width", 80}, {"height", 80}}},
                {"tolerance", 1e-4},
                {"camera", {{"type", "orthographic"}, {"position", {0, 0, 3}}, {"look_at", {0, 0, 0}}, {"height", 2.4},
                            {"near", 1}, {"far", 5}}},
                {"textures", {{"x", {{"type", "grid"}, {"file", vdb}}}}},
                {"objects", {object}}};
  };
  const barcast::FrameBuffer a = render(scene({{"type", "sphere"}, {"radius", 0.9}, {"displace", {{"texture", "x"}, {"amplitude", 0.6}}}}));
  const barcast::FrameBuffer b = render(scene({{"type", "expression"}, {"formula", "0.81 - x^2 - y^2 - z^2 + 0.6 * x"}}));
  const SameSurface same = compare_surfaces(a, b);
  EXPECT_GT(same.both, 2500);
  EXPECT_LE(same.differ, 3);
}

// Colour space and wrap defaults follow the file: a plain 8-bit PNG is sRGB-decoded unless told
// "linear"; a texture file made by make_texture (linearised, tagged as a texture) is read as
// stored; its stored wrap modes apply unless the scene gives "wrap".
TEST(Textures, ColourSpaceAndWrapFollowTheFile) {
  barcast::testing::TempDir dir;
  // Left half 128/255, right half 0: a step to tell wrap modes apart.
  OIIO::ImageBuf b(OIIO::ImageSpec(16, 16, 3, OIIO::TypeDesc::UINT8));
  OIIO::ImageBufAlgo::fill(b, {128 / 255.0f, 128 / 255.0f, 128 / 255.0f}, OIIO::ROI(0, 8, 0, 16, 0, 1, 0, 3));
  const std::string png = (dir.path / "grey.png").string(), tx = (dir.path / "grey.tx").string();
  ASSERT_TRUE(b.write(png));
  barcast::TextureMakeOptions make;
  make.wrap = "clamp";
  barcast::make_texture(png, tx, make);
  auto pixel = [&](const json& texture, double u) {
    // One pixel at (u, 0.5) of a plane facing the camera; nearest filtering reads one texel.
    json t = texture;
    t["filter"] = "nearest";
    t["mapping"] = {{"type", "planar"}};
    const barcast::FrameBuffer fb = render(plane_scene(0.01, 1, {{"t", t}}, {{"color", "t"}}, u, 0.5));
    return double(fb.r[0]);
  };
  const double decoded = std::pow((128 / 255.0 + 0.055) / 1.055, 2.4);
  EXPECT_NEAR(pixel({{"type", "image"}, {"file", png}}, 0.25), decoded, 1e-3);
  EXPECT_NEAR(pixel({{"type", "image"}, {"file", png}, {"colorspace", "linear"}}, 0.25), 128 / 255.0, 1e-3);
  EXPECT_NEAR(pixel({{"type", "image"}, {"file", tx}}, 0.25), decoded, 1e-3);  // linearised ahead, not twice
  // u = -0.25: the clamped file repeats its left edge (grey); the plain PNG repeats periodically
  // (u = 0.75: black); a scene's "wrap" overrides the file's.
  EXPECT_NEAR(pixel({{"type", "image"}, {"file", tx}}, -0.25), decoded, 1e-3);
  EXPECT_NEAR(pixel({{"type", "image"}, {"file", png}}, -0.25), 0, 1e-6);
  EXPECT_NEAR(pixel({{"type", "image"}, {"file", tx}, {"wrap", "periodic"}}, -0.25), 0, 1e-6);
}
