#pragma once
/// A renderable scene: camera, image settings, materials, lights, the object tree and fog volumes.
#include <array>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "camera.h"
#include "node.h"
#include "texture.h"
#include "volume.h"

namespace barcast {

/// Phong material. Colours are scene-linear. Any property may be set by a texture instead, mapped
/// in the frame of the object the material is assigned to.
struct Material {
  std::string name;
  glm::dvec3 color{0.8, 0.8, 0.8};
  double ambient = 0.1, diffuse = 0.8, specular = 0.3, shininess = 32, opacity = 1;
  glm::dvec3 emission{0, 0, 0};  ///< added to the shaded colour, unlit
  std::array<TextureBinding, kPropertyCount> textures{};

  bool textured() const {
    for (const TextureBinding& b : textures)
      if (b.bound()) return true;
    return false;
  }
  /// Whatever is behind may show through somewhere.
  bool may_be_translucent() const { return opacity < 1 || textures[size_t(Property::Opacity)].bound(); }
};

struct Light {
  enum class Type { Directional, Point } type = Type::Directional;
  glm::dvec3 direction{-1, -1, -1};  ///< directional: the direction light travels
  glm::dvec3 position{0, 0, 0};      ///< point
  glm::dvec3 color{1, 1, 1};
  double intensity = 1;              ///< point lights fall off as intensity / distance^2
};

struct Scene {
  Camera camera;
  int width = 512, height = 512;
  double tolerance = 1e-3;                 ///< depth tolerance along the ray, world units
  glm::dvec3 background{0, 0, 0};          ///< scene-linear; display outputs are composited over it
  glm::dvec3 ambient_light{1, 1, 1};       ///< multiplies each material's ambient term
  std::vector<Material> materials;         ///< index 0 is the default material
  std::vector<Texture> textures;           ///< referenced by materials' bindings and by each other
  std::vector<Light> lights;
  Node root;                               ///< union of the scene's objects
  std::vector<Volume> volumes;             ///< fog, composited over the surfaces
};

}  // namespace barcast
