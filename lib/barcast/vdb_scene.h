#pragma once
/// Scenes made from .vdb files: loading a grid as an object, and a whole scene for one file with the
/// camera and volume options of OpenVDB's `vdb_render`, so a vdb_render command line keeps its meaning.
#include <memory>
#include <string>

#include <glm/vec3.hpp>

#include "grid_object.h"
#include "scene.h"
#include "volume.h"

namespace barcast {

/// Loads the named float grid of a file (the first float grid when `name` is empty) as a level-set
/// object F = isovalue - phi and builds its bounds. Errors name the file and the grid.
std::shared_ptr<const GridObject> load_level_set(const std::string& path, const std::string& name, double isovalue);

/// Loads the named float grid of a file (the first float grid when `name` is empty) as the density of
/// a fog volume with vdb_render's defaults; `cutoff` is the density below which cells are empty. The
/// background must be below the cutoff (an infinite medium cannot be rendered). Optional grids of
/// the same file: `color` (vec3s, tints the scattering albedo) and `emission` (float).
Volume load_fog_volume(const std::string& path, const std::string& name, double cutoff, const std::string& color = "",
                       const std::string& emission = "");

/// A fog volume of a density grid already in memory (made from an expression, say): the checks and
/// defaults of load_fog_volume; `where` names it in messages.
Volume fog_volume_of(openvdb::FloatGrid::Ptr grid, const std::string& where, double cutoff);

/// vdb_render's options, with its defaults.
struct VdbRenderOptions {
  int width = 1920, height = 1080;
  std::string camera = "perspective";  ///< "persp[ective]" or "ortho[graphic]"
  glm::dvec3 translate{0, 0, 0};       ///< camera position
  glm::dvec3 rotate{0, 0, 0};          ///< degrees, about x, then y, then z
  bool has_rotate = false;
  glm::dvec3 lookat{0, 0, 0};
  bool has_lookat = false;             ///< neither rotate nor lookat: look at the grid's centre
  glm::dvec3 up{0, 1, 0};
  double focal = 50, aperture = 41.2152;  ///< mm; the horizontal field of view follows
  double fov = 0;                         ///< degrees, horizontal; > 0 overrides focal
  double frame = 1;                       ///< orthographic: frame width in world units
  double near = 1e-3, far = 3.4e38;       ///< the far plane is pulled in to the grid's bounds
  std::string name;                       ///< grid name; empty: the first float grid
  double isovalue = 0;                    ///< world units
  // Grids that are not level sets are rendered as fog, as vdb_render does.
  glm::dvec3 absorb{0.1}, scatter{1.5};   ///< per voxel
  glm::dvec3 light_dir{0.3, 0.3, 0};      ///< towards the light
  glm::dvec3 light_color{0.7, 0.7, 0.7};
  double step = 1;         ///< voxels
  /// Voxels. vdb_render's step along shadow rays (default 3); barcast's spacing of the shadow
  /// cache's lattice, whose cost hardly depends on it: the default of 1 keeps shadows accurate.
  double shadow_step = 1;
  double cutoff = 0.005;
  double gain = 0.2;  ///< vdb_render's weakening of shadow-ray extinction with distance; barcast's shadows are physical (gain 0)
};

/// A scene that renders one grid of a .vdb file as vdb_render would: a level set as a surface (a
/// headlight, the default material), any other float grid as a fog volume lit by -light; the camera
/// from the options.
Scene scene_from_vdb(const std::string& path, const VdbRenderOptions& opt);

}  // namespace barcast
