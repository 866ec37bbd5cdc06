#pragma once
/// Radiance and transmittance of a fog volume along one ray segment.
///
/// The ray is walked cell by cell over the density's non-empty cells (tiles and empty leaves crossed
/// whole). In each cell the density is a cubic along the ray, so the optical depth of any piece is
/// exact; a cell is cut into sub-steps no longer than `step` voxels and no thicker than a quarter of
/// optical depth (a whole one under the exponential source below). The source S (light scattered
/// towards the eye, plus emission) is evaluated at the sub-steps' ends and taken as linear in
/// between, which makes each sub-step's contribution a closed form (exact for a linear source in
/// uniform extinction); what is left is second order in the sub-step and smooth. Sub-steps follow
/// the cells the ray crosses, not a fixed spacing along it, so neighbouring pixels never sample in
/// lock step: there is nothing to band. (A jittered one-point rule, VolumeQuality::jittered_source,
/// is kept for comparison: it turns the same error into noise several times larger.)
///
/// Light reaching a point is attenuated by the optical path to the light: from a ShadowCache for
/// directional lights, by an exact march towards it for point lights (or for every light in
/// reference renders). At the default spacings (sub-steps and cache lattice of a voxel or more) the
/// cached paths are looked up where the ray enters and leaves each cell and taken as linear in
/// between: a cell is about a lattice spacing long, across which lookups interpolate anyway, and
/// the sub-steps a dense cell is cut into then cost no lookups of their own. Finer settings, asked
/// for accuracy, look up at every sub-step's ends. When every light is cached and no colour or
/// emission grid is sampled, each light's source along a cell is then its fixed weight times
/// e^-(extinction * a linear path): an exponential, whose integral against uniform extinction is
/// again a closed form, exact where the linear one is not. That is the default for grey fog under
/// directional lights; the linear source serves the rest.
#include <cstdint>
#include <memory>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "scene.h"
#include "shading.h"
#include "shadow_cache.h"
#include "volume.h"

namespace barcast {

/// How finely to integrate, beyond a volume's own settings; the defaults are what renders use.
struct VolumeQuality {
  bool cache_shadows = true;       ///< false: march every light sample's shadow ray exactly
  double max_optical_step = 0.25;  ///< optical depth of one sub-step, in its densest channel
  double step_scale = 1;           ///< multiplies Volume::step
  /// Sample the source once per sub-step at a jittered point instead of treating it as linear
  /// between the sub-step's ends: noise instead of a smooth (and smaller) error; for comparison.
  bool jittered_source = false;
};

struct VolumeSample {
  glm::dvec3 radiance{0};       ///< light leaving the segment towards the eye
  glm::dvec3 transmittance{1};  ///< of the whole segment, per channel
};

struct VolumeCounters {
  uint64_t cells = 0, substeps = 0, shadow_marches = 0;
};

class VolumeIntegrator {
 public:
  /// Prepares the lights (and builds a shadow cache per directional light, in parallel).
  VolumeIntegrator(const Volume& v, const std::vector<Light>& lights, const VolumeQuality& q = {});

  /// Per-thread state: accessors of the caches and optional grids.
  struct Scratch {
    explicit Scratch(const GridBounds& b) : blocks(b), shadow_blocks(b) {}
    BlockCache blocks;         ///< shared by this thread's primary walks: neighbours cross the same blocks
    BlockCache shadow_blocks;  ///< the same for shadow marches, which run inside a primary walk
    std::vector<ShadowCache::Accessor> caches;
    /// Per cache: the optical paths at a cell's entry and exit, and in between (integrate's).
    std::vector<double> entry_paths, exit_paths, paths;
    /// Per light, along the current ray (integrate's, with lights_only_): the phase, and the
    /// optical path and source at the last sub-step's end.
    std::vector<glm::dvec3> light_source;
    std::vector<double> light_phase, light_path;
    std::unique_ptr<openvdb::Vec3SGrid::ConstAccessor> color;
    std::unique_ptr<openvdb::FloatGrid::ConstAccessor> emission;
  };
  std::unique_ptr<Scratch> scratch() const;

  /// Integrates along the world segment from a to b (a nearer the eye); `jitter` in [0, 1) places
  /// the light samples within their sub-steps.
  VolumeSample integrate(const glm::dvec3& a, const glm::dvec3& b, double jitter, Scratch& s, VolumeCounters& c) const;

  /// What reaches world point p of light k (the scene's k-th light) through this volume, per
  /// channel: for surfaces inside or beneath fog. 1 where the way to the light misses the volume.
  glm::dvec3 transmittance_to_light(size_t k, const glm::dvec3& p, Scratch& s, VolumeCounters& c) const;

  /// Clips the index-space line p + t d, t in [t0, t1], to the box of the voxels that reach the
  /// cutoff (padded by the interpolant's reach); false when it misses the box.
  bool clip_to_box(const glm::dvec3& p, const glm::dvec3& d, double& t0, double& t1) const;
  const glm::dvec3& box_lo() const { return box_lo_; }
  const glm::dvec3& box_hi() const { return box_hi_; }

  const Volume& volume() const { return v_; }
  /// Scene world to the density grid's index space (affine).
  const glm::dmat4& world_to_index() const { return world_to_index_; }
  size_t cache_bytes() const;

 private:
  struct FogLight : PreparedLight {  ///< in world space
    explicit FogLight(const Light& l) : PreparedLight(l) {}
    int cache = -1;           ///< index into caches_
    glm::dvec3 weight{0};     ///< albedo * radiance, what a directional light scatters without a colour grid
  };
  /// The source at index point p: `cached_paths`, when given, holds the optical path to each
  /// cached light there (by FogLight::cache); without it they are looked up.
  glm::dvec3 source(const glm::dvec3& p, const glm::dvec3& ray_dir, const double* cached_paths, Scratch& s,
                    VolumeCounters& c) const;
  /// The phase function's value (relative to the isotropic one) from a light to the ray.
  double phase(const glm::dvec3& to_light, const glm::dvec3& ray_dir) const;
  /// The optical paths from index point p to every cached light, into out[cache].
  void cached_paths(const glm::dvec3& p, Scratch& s, double* out) const;
  /// From index point p towards the light: a direction (directional) or the offset to it (point).
  glm::dvec3 to_light_index(const FogLight& l, const glm::dvec3& p) const;
  /// Optical path from index point p to the light.
  double shadow_path(const FogLight& l, const glm::dvec3& p, Scratch& s, VolumeCounters& c) const;

  const Volume& v_;
  VolumeQuality q_;
  glm::dmat4 world_to_index_, index_to_world_;
  glm::dmat3 dir_to_index_;
  glm::dvec3 extinction_, albedo_;
  glm::dvec3 box_lo_, box_hi_;  ///< index box of the voxels that reach the cutoff, padded by a voxel
  double max_extinction_, step_;
  bool paths_per_cell_ = false;  ///< cached paths looked up at cell ends only (see above)
  bool lights_only_ = false;     ///< and every light cached, no colour or emission grid
  double dark_path_;  ///< optical path beyond which every channel's light is below kDark
  std::vector<FogLight> lights_;
  std::vector<std::unique_ptr<ShadowCache>> caches_;
};

}  // namespace barcast
