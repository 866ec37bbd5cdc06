#pragma once
/// Evaluating textures (texture.h) at shaded surface points, and the material they make there.
///
/// Images go through OpenImageIO's TextureSystem: MIP pyramids made on the fly for plain images
/// (or read from `barcast texture make` files), filtered over the pixel's footprint mapped to T
/// space, and cached for the whole process (a file changed on disk is read again at the next
/// frame). VDB grids are sampled trilinearly, formulas and objects evaluated at the point. One
/// TextureShader serves one frame; each thread brings its own Thread state. Lookups do not depend
/// on the thread that makes them, so images are the same for any thread count.
#include <cstdint>
#include <memory>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "camera.h"
#include "scene.h"

namespace barcast {

/// A shaded point as textures see it: world position, unit normal, the pixel footprint there
/// (pixel_footprint.h) and the map into the frame of the object the material belongs to.
struct SurfacePoint {
  glm::dvec3 p, n, dpdx, dpdy;
  glm::dmat4 world_to_object{1.0};
};

/// A texture's value at a point: its colour and its scalar (texture.h says which is which).
struct TextureSample {
  glm::dvec3 color{0.0};
  double scalar = 0;
};

/// What the image textures cost in a frame (OpenImageIO's cache statistics). The cache lives as
/// long as the process, so a sequence's later frames read little or nothing; concurrent renders
/// in one process count each other's reads.
struct TextureStats {
  uint64_t lookups = 0;        ///< filtered image lookups
  uint64_t bytes_read = 0;     ///< texel data read from files during the frame
  uint64_t cache_memory = 0;   ///< texel data held in the cache at the end of the frame
  uint64_t tiles = 0;          ///< tiles made (read or MIP-mapped) during the frame
  uint64_t files = 0;          ///< image files the cache knows
};

class TextureShader {
 public:
  /// Opens every image texture of the scene (a missing or unreadable file throws Error naming it
  /// and the texture), and prepares object textures for `view`.
  TextureShader(const Scene& scene, const View& view);
  ~TextureShader();
  TextureShader(const TextureShader&) = delete;
  TextureShader& operator=(const TextureShader&) = delete;

  struct Thread;
  std::unique_ptr<Thread, void (*)(Thread*)> thread() const;

  /// `m` with each textured property set from its texture at `sp`.
  Material apply(const Material& m, const SurfacePoint& sp, Thread& t) const;
  TextureStats stats() const;

 private:
  struct ObjectPoint;  // a SurfacePoint in the object frame
  static ObjectPoint object_point(const SurfacePoint& sp);
  /// Texture `index` at a point of the object frame.
  TextureSample sample(int index, const ObjectPoint& op, Thread& t) const;
  glm::dvec3 input(const ColorInput& c, const ObjectPoint& op, Thread& t) const;
  /// The colour of a two-colour texture at alpha a in [0, 1]: its outside mixed with its inside.
  glm::dvec3 between(const Texture& tex, double a, const ObjectPoint& op, Thread& t) const;

  const Scene& scene_;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace barcast
