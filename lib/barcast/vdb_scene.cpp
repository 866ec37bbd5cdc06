#include "vdb_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/vector_relational.hpp>

#include "error.h"
#include "vdb_file.h"

namespace barcast {

namespace {

std::shared_ptr<const GridObject> level_set_object(openvdb::FloatGrid::Ptr grid, const std::string& path, double isovalue) {
  const std::string where = path + ": grid '" + grid->getName() + "'";
  if (grid->getGridClass() == openvdb::GRID_FOG_VOLUME)
    throw Error(where + ": is a fog volume, not a level set (render it as a \"fog\" object)");
  // A narrow band holds distances up to its background; beyond it every value is clamped, so a
  // level outside the band is not a surface of the grid (OpenVDB's intersector refuses it too).
  const double band = std::fabs(double(grid->background()));
  if (band > 0 && !(std::fabs(isovalue) < band))
    throw Error(where + ": isovalue " + std::to_string(isovalue) + " is outside the narrow band (|phi| < " +
                std::to_string(band) + "), where the level set holds no surface");
  return std::make_shared<const GridObject>(grid, GridObject::Kind::LevelSet, isovalue, where);
}

Volume fog_volume(openvdb::FloatGrid::Ptr grid, const std::string& path, double cutoff, const std::string& color,
                  const std::string& emission) {
  const std::string where = path + ": grid '" + grid->getName() + "'";
  if (!(cutoff >= 0) || !std::isfinite(cutoff)) throw Error(where + ": the cutoff must be a number >= 0");
  if (grid->getGridClass() == openvdb::GRID_LEVEL_SET)
    throw Error(where + ": is a level set, not a fog volume (render it as a \"levelset\" object)");
  if (!(grid->background() < cutoff))
    throw Error(where + ": background density " + std::to_string(grid->background()) +
                " is not below the cutoff " + std::to_string(cutoff) + " (the medium would fill all space)");
  Volume v;
  v.cutoff = cutoff;
  v.where = where;
  v.density = std::make_shared<const GridObject>(grid, GridObject::Kind::Density, cutoff, where);
  // read_*_grid refuse non-affine transforms, naming the file and grid.
  if (!color.empty()) v.color = read_vec3_grid(path, color);
  if (!emission.empty()) v.emission = read_float_grid(path, emission);
  return v;
}

}  // namespace

std::shared_ptr<const GridObject> load_level_set(const std::string& path, const std::string& name, double isovalue) {
  return level_set_object(read_float_grid(path, name), path, isovalue);
}

Volume fog_volume_of(openvdb::FloatGrid::Ptr grid, const std::string& where, double cutoff) {
  return fog_volume(grid, where, cutoff, "", "");
}

Volume load_fog_volume(const std::string& path, const std::string& name, double cutoff, const std::string& color,
                       const std::string& emission) {
  return fog_volume(read_float_grid(path, name), path, cutoff, color, emission);
}

Scene scene_from_vdb(const std::string& path, const VdbRenderOptions& opt) {
  if (opt.has_rotate && opt.has_lookat) throw Error("specify -lookat or -rotate, but not both");
  const bool perspective = opt.camera.rfind("persp", 0) == 0;
  if (!perspective && opt.camera.rfind("ortho", 0) != 0)
    throw Error("-camera " + opt.camera + ": expected perspective or orthographic");
  if (!(opt.near > 0) || !(opt.far > opt.near)) throw Error("-near and -far: expected 0 < near < far");

  openvdb::FloatGrid::Ptr read = read_float_grid(path, opt.name);
  const bool level_set = read->getGridClass() == openvdb::GRID_LEVEL_SET;
  std::shared_ptr<const GridObject> object;
  Volume fog;
  if (level_set) {
    object = level_set_object(read, path, opt.isovalue);
  } else {
    fog = fog_volume(read, path, opt.cutoff, "", "");
    fog.absorb = opt.absorb, fog.scatter = opt.scatter;
    fog.step = opt.step, fog.shadow_step = opt.shadow_step;
    for (auto [value, option] : {std::pair{opt.step, "-step"}, {opt.shadow_step, "-shadowstep"}})
      if (!(value > 0) || !std::isfinite(value)) throw Error(std::string(option) + ": expected a positive number of voxels");
    for (auto [value, option] : {std::pair{opt.absorb, "-absorb"}, {opt.scatter, "-scatter"}})
      if (glm::any(glm::lessThan(value, glm::dvec3(0)))) throw Error(std::string(option) + ": expected coefficients >= 0");
    object = fog.density;
  }
  const openvdb::FloatGrid& grid = object->grid();
  // World bounds of the active voxels (padded by a voxel: the interpolant reaches that far).
  const openvdb::CoordBBox ib = grid.evalActiveVoxelBoundingBox();
  if (ib.empty()) throw Error(object->where() + ": has no active voxels");
  glm::dvec3 corners[8];
  glm::dvec3 centre(0);
  for (int k = 0; k < 8; ++k) {
    openvdb::Vec3d c(k & 1 ? ib.max().x() + 1 : ib.min().x() - 1, k & 2 ? ib.max().y() + 1 : ib.min().y() - 1,
                     k & 4 ? ib.max().z() + 1 : ib.min().z() - 1);
    openvdb::Vec3d w = grid.indexToWorld(c);
    corners[k] = {w.x(), w.y(), w.z()};
  }
  openvdb::Vec3d mid = grid.indexToWorld(ib.getCenter());
  centre = {mid.x(), mid.y(), mid.z()};

  Scene s;
  s.width = opt.width, s.height = opt.height;
  Camera& c = s.camera;
  c.type = perspective ? Camera::Type::Perspective : Camera::Type::Orthographic;
  c.position = opt.translate;
  if (opt.has_rotate) {
    glm::dmat4 r(1.0);
    r = glm::rotate(r, glm::radians(opt.rotate.z), glm::dvec3(0, 0, 1));
    r = glm::rotate(r, glm::radians(opt.rotate.y), glm::dvec3(0, 1, 0));
    r = glm::rotate(r, glm::radians(opt.rotate.x), glm::dvec3(1, 0, 0));
    c.look_at = c.position + glm::dvec3(r * glm::dvec4(0, 0, -1, 0));
    c.up = glm::dvec3(r * glm::dvec4(0, 1, 0, 0));
  } else {
    c.look_at = opt.has_lookat ? opt.lookat : centre;
    c.up = opt.up;
  }
  const glm::dvec3 dir = c.look_at - c.position;
  if (glm::length(dir) == 0) throw Error("the camera looks at its own position; move it with -translate");
  if (glm::length(glm::cross(dir, c.up)) == 0) throw Error("-up is parallel to the view direction");
  c.aperture = opt.aperture;
  c.focal = opt.fov > 0 ? opt.aperture / (2 * std::tan(glm::radians(opt.fov) / 2)) : opt.focal;
  c.height = opt.frame * double(opt.height) / double(opt.width);
  // vdb_render's planes are limits, not framing: pull them in to the grid's depth range, which keeps
  // the view's depth resolution where the surface is (the image is the same).
  const glm::dvec3 view = glm::normalize(dir);
  double dmin = std::numeric_limits<double>::infinity(), dmax = -dmin;
  for (const glm::dvec3& p : corners) {
    const double d = glm::dot(p - c.position, view);
    dmin = std::min(dmin, d), dmax = std::max(dmax, d);
  }
  const double pad = 1e-3 * (dmax - dmin);
  c.near = std::max(opt.near, dmin - pad);
  c.far = std::min(opt.far, dmax + pad);
  if (!(c.far > c.near)) throw Error(object->where() + ": lies outside the camera's near and far planes");
  s.tolerance = 1e-3 * grid.voxelSize()[0];
  s.background = {0, 0, 0};
  Material m{"default"};
  m.color = {1, 1, 1};
  m.ambient = 0.05, m.diffuse = 0.95, m.specular = 0.15, m.shininess = 40;
  s.materials.push_back(m);
  if (!level_set) {
    if (!(glm::length(opt.light_dir) > 0)) throw Error("-light: the direction must not be zero");
    Light sun;
    sun.type = Light::Type::Directional;
    sun.direction = -glm::normalize(opt.light_dir);  // vdb_render gives the direction towards the light
    sun.color = opt.light_color;
    s.lights.push_back(sun);
    s.volumes.push_back(fog);
    s.root.kind = NodeKind::Union;  // no surfaces
    return s;
  }
  Light headlight;
  headlight.type = Light::Type::Directional;
  headlight.direction = view;
  s.lights.push_back(headlight);
  Node n;
  n.kind = NodeKind::Grid;
  n.grid = object;
  n.id = 1;
  n.material = 0;
  n.where = object->where();
  s.root.kind = NodeKind::Union;
  s.root.children.push_back(n);
  return s;
}

}  // namespace barcast
