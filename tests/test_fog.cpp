// Fog volumes: exact optical paths along lines, the shadow cache against exact shadow marches, the
// integrator against the closed form of a homogeneous slab, convergence to a fine reference, culling
// that never changes an image, and thread-count determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <glm/geometric.hpp>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/LevelSetUtil.h>

#include "barcast/density_line.h"
#include "barcast/error.h"
#include "barcast/quadric.h"
#include "barcast/renderer.h"
#include "barcast/shadow_cache.h"

namespace barcast {
namespace {

/// A ball of fog: density 1 inside, ramping to 0 across the narrow band, times a smooth ripple so
/// the density varies inside too.
openvdb::FloatGrid::Ptr fog_ball(double voxel = 0.05, bool ripple = true) {
  auto g = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.05f, -0.1f, 0.0f), float(voxel));
  openvdb::tools::sdfToFogVolume(*g);
  if (ripple)
    for (auto it = g->tree().beginValueOn(); it; ++it) {
      const openvdb::Vec3d p = g->indexToWorld(it.getCoord());
      it.setValue(*it * float(0.6 + 0.4 * std::sin(5 * p.x()) * std::cos(4 * p.y() + 1)));
    }
  return g;
}

std::shared_ptr<const GridObject> density(openvdb::FloatGrid::Ptr g, double cutoff = 0.005) {
  return std::make_shared<const GridObject>(g, GridObject::Kind::Density, cutoff, "test fog");
}

/// The integral of BoxSampler's density along a segment by a fine midpoint rule (cells below the
/// cutoff at every corner count as empty, as they do for the renderer).
double sampled_path(const GridObject& d, glm::dvec3 a, glm::dvec3 b, int n) {
  openvdb::FloatGrid::ConstAccessor acc = d.grid().getConstAccessor();
  const double cutoff = -d.bounds().offset();
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    const glm::dvec3 p = a + (b - a) * ((k + 0.5) / n);
    const openvdb::Coord c(int(std::floor(p.x)), int(std::floor(p.y)), int(std::floor(p.z)));
    bool any = false;
    for (int j = 0; j < 8; ++j) any |= acc.getValue(c.offsetBy(j >> 2, (j >> 1) & 1, j & 1)) >= cutoff;
    if (!any) continue;
    float v;
    openvdb::tools::BoxSampler::sample(acc, openvdb::Vec3d(p.x, p.y, p.z), v);
    sum += v;
  }
  return sum * glm::length(b - a) / n;
}

TEST(DensityLine, PathIsTheExactIntegralOfTheTrilinearDensity) {
  auto d = density(fog_ball());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-25, 25);
  for (int k = 0; k < 60; ++k) {
    const glm::dvec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    const double len = glm::length(b - a);
    const double exact = DensityLine(*d, a, (b - a) / len).path(0, len, 1e300);
    const double sampled = sampled_path(*d, a, b, 200000);
    EXPECT_NEAR(exact, sampled, 1e-4 * (1 + sampled)) << "segment " << k;
  }
}

TEST(DensityLine, CellsOnAnEmptyTilesUpperFacesSeeTheDensityBeyondThem) {
  // Empty 8^3 tiles whose cells on their upper faces reach into leaves holding a dense voxel just
  // past a face (the tile at the origin, one past each face) or past the far corner only (the
  // tile at x = 32): a walk may cross a tile together with those cells only where every voxel they
  // read is empty (GridBounds::Block::closed), which is not the case here.
  auto g = openvdb::FloatGrid::create(0.0f);
  const openvdb::Coord corner_tile(32, 0, 0);
  g->tree().addTile(1, openvdb::Coord(0), 0.0f, true);
  g->tree().addTile(1, corner_tile, 0.0f, true);
  for (int a = 0; a < 3; ++a) {
    openvdb::Coord c(3, 3, 3);
    c[a] = 8;
    g->tree().setValue(c, 1.0f);
  }
  g->tree().setValue(corner_tile.offsetBy(8), 1.0f);
  ASSERT_TRUE(g->tree().isValueOn(openvdb::Coord(2, 5, 6)));
  ASSERT_FALSE(g->tree().probeConstLeaf(openvdb::Coord(0)));  // still tiles
  ASSERT_FALSE(g->tree().probeConstLeaf(corner_tile));
  auto d = density(g);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.01, 7.99);
  int dense = 0;
  for (int k = 0; k < 300; ++k) {
    // Segments in a tile's cells, half of them ending in the top layer's cells next to a dense
    // voxel: at the origin those with corners at 8 along one axis and 3 along the others, at the
    // corner tile the last cell (7, 7, 7).
    glm::dvec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng));
    const bool at_corner = k % 3 == 2;
    if (k % 2 && at_corner) b = 7.0 + b / 8.0;
    if (k % 2 && !at_corner) b = 2.0 + b / 4.0, b[k / 2 % 3] = 7 + (b[k / 2 % 3] - 2) / 2;
    if (k % 4 == 1) std::swap(a, b);
    if (at_corner) a.x += corner_tile.x(), b.x += corner_tile.x();
    const double len = glm::length(b - a);
    const double exact = DensityLine(*d, a, (b - a) / len).path(0, len, 1e300);
    const double sampled = sampled_path(*d, a, b, 20000);
    EXPECT_NEAR(exact, sampled, 1e-3 * (1 + sampled)) << "segment " << k;
    dense += sampled > 1e-3;
  }
  EXPECT_GT(dense, 60);  // the test reaches the faces' cells
}

TEST(ShadowCache, TransmittanceMatchesExactShadowMarches) {
  // vdb_render's default extinction (0.1 + 1.5 per voxel): a voxel of dense fog leaves 20% of the
  // light, so the lit shell the eye sees is about a voxel deep, where lookups are hardest.
  const double sigma = 1.6;
  auto d = density(fog_ball());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-22, 22);
  for (glm::dvec3 light : {glm::dvec3(0.3, 0.3, 0), glm::dvec3(-0.2, 0.5, 0.9), glm::dvec3(0, 0, -1)}) {
    ShadowCache cache(*d, light, 1.0);
    ShadowCache::Accessor acc = cache.accessor();
    const glm::dvec3 l = glm::normalize(light);
    openvdb::FloatGrid::ConstAccessor g = d->grid().getConstAccessor();
    std::vector<double> err;
    while (err.size() < 3000) {
      const glm::dvec3 p(u(rng), u(rng), u(rng));
      float v;
      openvdb::tools::BoxSampler::sample(g, openvdb::Vec3d(p.x, p.y, p.z), v);
      if (v < 0.01) continue;  // light samples are taken where there is density
      const double exact = DensityLine(*d, p, l).path(0, 1e9, 1e300);
      err.push_back(std::fabs(std::exp(-sigma * cache.path(p, acc)) - std::exp(-sigma * exact)));
    }
    std::sort(err.begin(), err.end());
    double mean = 0;
    for (double e : err) mean += e / double(err.size());
    const double p99 = err[err.size() * 99 / 100];
    std::printf("light %.2f,%.2f,%.2f: |dT| mean %.2e p99 %.2e max %.2e (%zu lattice bricks)\n", l.x, l.y, l.z, mean, p99,
                err.back(), cache.lattice_bricks());
    // Measured: mean 1.8e-3 to 5.4e-3, p99 0.033 to 0.065 (the worst at the terminator).
    EXPECT_LT(mean, 0.008);
    EXPECT_LT(p99, 0.1);
  }
}

/// A scene of one fog volume seen by an orthographic or perspective camera from +z.
Scene fog_scene(Volume v, bool perspective, int size = 64) {
  Scene s;
  s.width = s.height = size;
  s.camera.type = perspective ? Camera::Type::Perspective : Camera::Type::Orthographic;
  s.camera.position = {0, 0, 4};
  s.camera.look_at = {0, 0, 0};
  s.camera.fov_y = 40;
  s.camera.height = 2.6;
  s.camera.near = 1;
  s.camera.far = 7;
  s.materials.push_back(Material{"default"});
  s.volumes.push_back(std::move(v));
  return s;
}

Volume volume_of(openvdb::FloatGrid::Ptr g, glm::dvec3 absorb, glm::dvec3 scatter) {
  Volume v;
  v.density = density(g, v.cutoff);
  v.absorb = absorb, v.scatter = scatter;
  v.where = "test fog";
  return v;
}

RenderOptions colour_only() {
  RenderOptions o;
  o.aovs = Aovs{true, false, false, false, false};
  return o;
}

TEST(Fog, HomogeneousSlabLitFromTheEyeMatchesItsClosedForm) {
  // A slab 12 voxels deep, wide beyond the view, lit along the view direction: the light reaching
  // a point has crossed the same path P(z) as the view ray, so L = light * s/(2t) (1 - e^(-2 t P))
  // and T = e^(-t P) for any density profile, with P the whole slab's path (rho * 12: the one-voxel
  // ramps of the interpolant at both faces add half a voxel each).
  const double rho = 0.7, voxel = 0.1;
  auto g = openvdb::FloatGrid::create(0.0f);
  g->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  g->denseFill(openvdb::CoordBBox(openvdb::Coord(-40, -40, -6), openvdb::Coord(40, 40, 5)), float(rho), true);
  const glm::dvec3 absorb(0.05, 0.1, 0.2), scatter(0.3, 0.2, 0.1), light(0.9, 1.0, 0.8);
  Scene s = fog_scene(volume_of(g, absorb, scatter), false, 16);
  s.camera.height = 4;
  Light l;
  l.direction = {0, 0, -1}, l.color = light;
  s.lights = {l};
  const double path = rho * 12;
  // Default settings, where the source is exponential between sub-step ends, which is exact for
  // the linear paths to a light along the view; 16 times finer (linear source) with exact shadow
  // marches; as fine with the shadow cache, whose linear interpolation of the path across the
  // front face's ramp cell is what remains.
  const double limit[3] = {1e-6, 2e-4, 4e-3};
  for (int mode = 0; mode < 3; ++mode) {
    const bool fine = mode > 0;
    RenderOptions o = colour_only();
    if (fine) o.volume_quality.max_optical_step = 0.01, o.volume_quality.step_scale = 1.0 / 16;
    o.volume_quality.cache_shadows = mode != 1;
    FrameBuffer fb = render(s, o);
    double worst = 0;
    for (int c = 0; c < 3; ++c) {
      const double t = absorb[c] + scatter[c];
      const double L = light[c] * scatter[c] / (2 * t) * (1 - std::exp(-2 * t * path));
      const auto& ch = c == 0 ? fb.r : c == 1 ? fb.g : fb.b;
      for (float v : ch) worst = std::max(worst, std::fabs(v - L) / L);
    }
    const glm::dvec3 t = absorb + scatter;
    const double T = (std::exp(-t.x * path) + std::exp(-t.y * path) + std::exp(-t.z * path)) / 3;
    for (float a : fb.a) EXPECT_NEAR(a, 1 - T, 1e-5);
    EXPECT_LT(worst, limit[mode]) << "mode " << mode;
  }
}

/// RMS difference of the colour channels.
double rmse(const FrameBuffer& a, const FrameBuffer& b) {
  double sum = 0;
  for (auto ch : {&FrameBuffer::r, &FrameBuffer::g, &FrameBuffer::b})
    for (size_t k = 0; k < (a.*ch).size(); ++k) sum += std::pow(double((a.*ch)[k]) - double((b.*ch)[k]), 2);
  return std::sqrt(sum / (3.0 * double(a.r.size())));
}

Scene lit_ball() {
  Scene s = fog_scene(volume_of(fog_ball(0.04), glm::dvec3(0.1), glm::dvec3(1.5)), true, 64);
  Light l;
  l.direction = -glm::normalize(glm::dvec3(0.3, 0.3, 0));  // vdb_render's default light
  l.color = glm::dvec3(0.7);
  s.lights = {l};
  return s;
}

TEST(Fog, DefaultSettingsAreWithinTheTargetRmseOfAConvergedReference) {
  // vdb_render's default coefficients (dense: 1.6 per voxel), a rippled density and its shadows:
  // the reference integrates 16 times finer and marches every shadow ray exactly.
  Scene s = lit_ball();
  RenderOptions fine = colour_only();
  fine.volume_quality.cache_shadows = false;
  fine.volume_quality.step_scale = 1.0 / 16, fine.volume_quality.max_optical_step = 0.02;
  const FrameBuffer ref = render(s, fine);
  const FrameBuffer fb = render(s, colour_only());
  double mean = 0;
  for (float v : ref.r) mean += v / double(ref.r.size());
  const double e = rmse(fb, ref);
  std::printf("RMSE %.4f (reference mean %.4f)\n", e, mean);
  EXPECT_GT(mean, 0.01);
  EXPECT_LT(e, 0.01);
}

TEST(Fog, TwoLightsWithAPhaseFunctionAddUpAndConverge) {
  // Two cached suns of different colours and a forward-scattering phase: the default integrator
  // takes each light's source as its own exponential, so the image of both is the sum of the
  // images of each (the transmittance does not depend on the lights), and it converges to a
  // reference 16 times finer with exact shadow marches as far as the cache's lattice allows.
  Scene s = lit_ball();
  s.volumes[0].phase_g = 0.5;
  Light other;
  other.direction = -glm::normalize(glm::dvec3(-0.2, 0.5, -0.6));
  other.color = glm::dvec3(0.2, 0.4, 0.9);
  Scene a = s, b = s;
  b.lights = {other};
  s.lights.push_back(other);
  const FrameBuffer both = render(s, colour_only()), fa = render(a, colour_only()), fb = render(b, colour_only());
  for (size_t k = 0; k < both.r.size(); ++k) {
    EXPECT_NEAR(both.r[k], fa.r[k] + fb.r[k], 1e-5 * (1 + both.r[k]));
    EXPECT_NEAR(both.b[k], fa.b[k] + fb.b[k], 1e-5 * (1 + both.b[k]));
  }
  RenderOptions fine = colour_only();
  fine.volume_quality.cache_shadows = false;
  fine.volume_quality.step_scale = 1.0 / 16, fine.volume_quality.max_optical_step = 0.02;
  const FrameBuffer ref = render(s, fine);
  double mean = 0;
  for (float v : ref.b) mean += v / double(ref.b.size());
  EXPECT_GT(mean, 0.01);
  // Measured 0.0104 against a blue mean of 0.087 (a lookup at every sub-step end under the linear
  // source, as before per-cell paths and the exponential source, measured 0.0113).
  EXPECT_LT(rmse(both, ref), 0.011);
}

TEST(Fog, CullingNeverDropsAPixelWithDensity) {
  Scene s = lit_ball();
  s.camera.position = {0, 0, 6}, s.camera.look_at = {1.4, 0.9, 0}, s.camera.far = 10;  // the ball in a corner
  RenderStats st;
  const FrameBuffer fb = render(s, colour_only(), &st);
  EXPECT_GT(st.volumes.bars_culled, 0u);
  const View view(s.camera, s.width, s.height);
  const VolumeIntegrator vi(s.volumes[0], s.lights);
  auto scratch = vi.scratch();
  VolumeCounters c;
  int checked = 0;
  for (int j = 0; j < s.height; ++j)
    for (int i = 0; i < s.width; ++i) {
      if (fb.a[fb.index(i, j)] != 0) continue;
      const double x = view.pixel_x(i), y = view.pixel_y(j);
      const VolumeSample v = vi.integrate(view.to_world(x, y, -1), view.to_world(x, y, 1), 0.5, *scratch, c);
      EXPECT_EQ(v.transmittance, glm::dvec3(1)) << "pixel " << i << "," << j;
      ++checked;
    }
  EXPECT_GT(checked, 1000);
}

TEST(Fog, ImageDoesNotDependOnTheThreadCount) {
  Scene s = lit_ball();
  RenderOptions one = colour_only(), two = colour_only();
  one.threads = 1, two.threads = 2;
  const FrameBuffer a = render(s, one), b = render(s, two);
  EXPECT_EQ(a.r, b.r);
  EXPECT_EQ(a.a, b.a);
}

TEST(Fog, CompositesOverTheSurfacesBehindIt) {
  // A slab of fog in front of an opaque sphere: the pixel is the fog's light plus its
  // transmittance times the sphere's colour, and the surface AOVs stay the sphere's.
  auto g = openvdb::FloatGrid::create(0.0f);
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
  g->denseFill(openvdb::CoordBBox(openvdb::Coord(-40, -40, 10), openvdb::Coord(40, 40, 14)), 0.5f, true);  // z 0.9 to 1.5 with its ramps
  Scene fog = fog_scene(volume_of(g, glm::dvec3(0.05), glm::dvec3(0.3)), true, 24);
  Scene surface = fog;
  surface.volumes.clear();
  Node ball;
  ball.kind = NodeKind::Quadric;
  ball.quadric = Quadric::from_coefficients({-1, -1, -1, 0, 0, 0, 0, 0, 0, 0.64});  // radius 0.8
  ball.material = 0, ball.id = 1;
  surface.root.children.push_back(ball);
  Scene both = surface;
  both.volumes = fog.volumes;
  RenderOptions o;
  const FrameBuffer f = render(fog, o), sf = render(surface, o), b = render(both, o);
  int covered = 0;
  for (size_t k = 0; k < b.r.size(); ++k) {
    EXPECT_EQ(b.z[k], sf.z[k]);
    EXPECT_EQ(b.id[k], sf.id[k]);
    if (sf.a[k] == 0) {
      EXPECT_NEAR(b.r[k], f.r[k], 1e-6);
      continue;
    }
    ++covered;
    const double t = 1 - f.a[k];  // grey fog: the transmittance of every channel
    EXPECT_NEAR(b.r[k], f.r[k] + t * sf.r[k], 1e-5);
    EXPECT_NEAR(b.a[k], 1.0, 1e-6);
  }
  EXPECT_GT(covered, 50);
}

TEST(Fog, ColourGridTintsTheAlbedoAndEmissionGlowsByOpticalDepth) {
  // The slab of the closed-form test, with no light: an emission grid of constant value e (colour
  // c) gives L = c e (1 - e^-tP) exactly (a constant source). Then lit, with a colour grid of
  // constant (1, 0.5, 0): each channel of the lit image scales by its tint.
  const double rho = 0.7, voxel = 0.1;
  auto g = openvdb::FloatGrid::create(0.0f);
  g->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  const openvdb::CoordBBox box(openvdb::Coord(-40, -40, -6), openvdb::Coord(40, 40, 5));
  g->denseFill(box, float(rho), true);
  auto emission = openvdb::FloatGrid::create(0.0f);
  emission->setTransform(openvdb::math::Transform::createLinearTransform(voxel));
  emission->denseFill(box.expandBy(2), 0.8f, true);
  auto tint = openvdb::Vec3SGrid::create(openvdb::Vec3s(0));
  tint->setTransform(openvdb::math::Transform::createLinearTransform(voxel / 2));  // a transform of its own
  tint->denseFill(openvdb::CoordBBox(openvdb::Coord(-90, -90, -20), openvdb::Coord(90, 90, 20)), openvdb::Vec3s(1, 0.5f, 0), true);

  Volume glow = volume_of(g, glm::dvec3(0.1), glm::dvec3(0.2));
  glow.emission = emission;
  glow.emission_color = {1, 0.5, 0.25};
  Scene s = fog_scene(glow, false, 8);
  s.camera.height = 4;
  s.lights.clear();
  const FrameBuffer fb = render(s, colour_only());
  const double expected = 0.8 * (1 - std::exp(-0.3 * rho * 12));
  for (size_t k = 0; k < fb.r.size(); ++k) {
    EXPECT_NEAR(fb.r[k], expected, 1e-4 * expected);
    EXPECT_NEAR(fb.g[k], 0.5 * expected, 1e-4 * expected);
    EXPECT_NEAR(fb.b[k], 0.25 * expected, 1e-4 * expected);
  }

  Scene lit = fog_scene(volume_of(g, glm::dvec3(0.1), glm::dvec3(0.2)), false, 8);
  lit.camera.height = 4;
  Light l;
  l.direction = {0, 0, -1};
  lit.lights = {l};
  // A white colour grid leaves the albedo as it is, but a grid sampled per point takes the linear
  // source instead of the exponential one of plain grey fog: the two agree to the linear one's error.
  Scene white = lit, tinted = lit;
  auto ones = openvdb::Vec3SGrid::create(openvdb::Vec3s(0));
  ones->setTransform(tint->transform().copy());
  ones->denseFill(openvdb::CoordBBox(openvdb::Coord(-90, -90, -20), openvdb::Coord(90, 90, 20)), openvdb::Vec3s(1), true);
  white.volumes[0].color = ones;
  tinted.volumes[0].color = tint;
  const FrameBuffer grey = render(lit, colour_only()), plain = render(white, colour_only()),
                    coloured = render(tinted, colour_only());
  for (size_t k = 0; k < plain.r.size(); ++k) {
    EXPECT_GT(plain.r[k], 0.1f);
    EXPECT_NEAR(plain.r[k], grey.r[k], 1e-2 * grey.r[k]);
    EXPECT_NEAR(coloured.r[k], plain.r[k], 1e-6);
    EXPECT_NEAR(coloured.g[k], 0.5 * plain.g[k], 1e-6);
    EXPECT_EQ(coloured.b[k], 0.0f);
  }
}

TEST(Fog, ShadowsTheSurfacesBeneathIt) {
  // A slab of fog between the sun (straight above) and a floor, the camera beneath the slab: the
  // floor's diffuse light is the sun's times e^(-t P), P the slab's whole path (rho * 6 voxels).
  const double rho = 0.5;
  auto g = openvdb::FloatGrid::create(0.0f);
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.1));
  g->denseFill(openvdb::CoordBBox(openvdb::Coord(-60, 15, -60), openvdb::Coord(60, 20, 60)), float(rho), true);
  Scene s = fog_scene(volume_of(g, glm::dvec3(0.1, 0.2, 0.3), glm::dvec3(0.2)), true, 32);
  s.camera.position = {0, 0.8, 3}, s.camera.look_at = {0, 0, 0};
  Light sun;
  sun.direction = {0, -1, 0};
  s.lights = {sun};
  Material floor{"floor"};
  floor.ambient = 0.1, floor.specular = 0;
  s.materials = {floor};
  Node ground;
  ground.kind = NodeKind::Quadric;
  ground.quadric = Quadric::from_coefficients({0, 0, 0, 0, 0, 0, 0, -1, 0, 0});  // y <= 0
  ground.material = 0, ground.id = 1;
  s.root.children.push_back(ground);
  Scene clear = s;
  clear.volumes.clear();
  const FrameBuffer shaded = render(s, RenderOptions{}), open = render(clear, RenderOptions{});
  const glm::dvec3 t = glm::dvec3(0.3, 0.4, 0.5) * (rho * 6);
  int floor_pixels = 0;
  for (size_t k = 0; k < open.r.size(); ++k) {
    if (open.a[k] == 0) continue;
    ++floor_pixels;
    const double ambient = 0.1 * 0.8;  // ambient weight times the default colour, white ambient light
    const float* ch[3] = {&shaded.r[k], &shaded.g[k], &shaded.b[k]};
    const float* op[3] = {&open.r[k], &open.g[k], &open.b[k]};
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(*ch[c] - ambient, (*op[c] - ambient) * std::exp(-t[c]), 2e-3) << "pixel " << k << " channel " << c;
  }
  EXPECT_GT(floor_pixels, 300);
}

TEST(Fog, MoreVolumesThanABarCanTrackAreAClearError) {
  Scene s = fog_scene(volume_of(fog_ball(0.1, false), glm::dvec3(0.1), glm::dvec3(0.5)), false, 8);
  s.volumes.resize(65, s.volumes[0]);
  try {
    render(s, colour_only());
    FAIL() << "65 fog volumes rendered";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at most 64 fog volumes"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace barcast
