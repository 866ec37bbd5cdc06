#pragma once
/// Textures as objects (the seed's section on textures): a texture is any object - an image, a VDB
/// grid, a formula, a freeform tree - whose value at a point, mapped M -> T, sets a property of
/// another object. Plain data; evaluation is texture_shader.h's.
///
/// Every texture gives a colour and a scalar at a point of T space:
///  - image:      the filtered RGB of a 2-D image (OpenImageIO's TextureSystem, MIP-mapped); scalar =
///                luminance (one-channel images: the channel);
///  - contour:    a contour texture (texture_make.h): sharp-edged coverage mixing `outside` and
///                `inside` colours; scalar = the coverage;
///  - float grid: a VDB float grid sampled trilinearly in its world space; scalar = the value;
///  - vec3 grid:  a VDB vec3 grid; colour = the vector, scalar = its luminance;
///  - expression: a formula of (u, v, w) = (x, y, z); scalar = its value;
///  - object:     a scene node's F (positive inside); scalar = F.
/// Scalar textures give colour through `ramp` (stops of scalar -> colour), or `inside` where the
/// scalar is >= 0 and `outside` elsewhere (with an edge one pixel wide), or else the scalar as grey. Every colour input
/// (`tint`, `inside`, `outside`) may be another texture: chains.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <glm/vec3.hpp>
#include <openvdb/openvdb.h>

#include "mapping.h"

namespace barcast {

struct Node;
namespace expr {
struct Tape;
}

/// The properties of a material that a texture can set.
enum class Property : uint8_t { Color, Ambient, Diffuse, Specular, Shininess, Opacity, Emission };
inline constexpr size_t kPropertyCount = 7;
inline constexpr const char* kPropertyNames[kPropertyCount] = {"color",     "ambient", "diffuse", "specular",
                                                               "shininess", "opacity", "emission"};

/// A property set by a texture: value = offset + scale * (the texture's colour or scalar).
struct TextureBinding {
  int texture = -1;  ///< index into Scene::textures; -1: the material's own value
  double scale = 1, offset = 0;
  bool bound() const { return texture >= 0; }
};

/// A colour that is a constant or another texture's colour.
struct ColorInput {
  glm::dvec3 value{1, 1, 1};
  int texture = -1;
};

/// Piecewise-linear map of scalars to colours; below the first stop its colour, above the last its.
struct ColorRamp {
  std::vector<std::pair<double, glm::dvec3>> stops;  ///< increasing positions
  bool empty() const { return stops.empty(); }
  glm::dvec3 at(double s) const;
};

struct Texture {
  enum class Kind { Image, Contour, FloatGrid, Vec3Grid, Expression, Object };
  enum class Filter { Nearest, Bilinear, Trilinear, Anisotropic };
  enum class Wrap { FromFile, Black, Clamp, Periodic, Mirror };  ///< FromFile: the file's wrapmodes
  enum class ColorSpace { Auto, Linear, SRGB };

  std::string name;
  Kind kind = Kind::Image;
  Mapping mapping;
  std::string where;  ///< "scene.json: (root).textures.marble", for messages

  // Image and contour textures.
  std::string file;
  Filter filter = Filter::Anisotropic;
  Wrap wrap_s = Wrap::FromFile, wrap_t = Wrap::FromFile;  ///< FromFile without wrapmodes in the file: periodic
  /// Auto: images tagged sRGB, and untagged 8-bit images that are not texture files, are decoded
  /// (after filtering: make textures ahead with `barcast texture make` to filter in linear).
  ColorSpace color_space = ColorSpace::Auto;
  // Grid textures.
  openvdb::FloatGrid::ConstPtr float_grid;
  openvdb::Vec3SGrid::ConstPtr vec3_grid;
  // Expression textures.
  std::shared_ptr<const expr::Tape> expression;
  // Object textures.
  std::shared_ptr<const Node> object;

  ColorRamp ramp;
  ColorInput tint{{1, 1, 1}, -1};     ///< multiplies the colour
  ColorInput inside{{1, 1, 1}, -1};   ///< contour and scalar textures without a ramp
  ColorInput outside{{0, 0, 0}, -1};
  bool colours_given = false;         ///< "inside" or "outside" was given

  /// The colour is `inside` or `outside` by the sign of the scalar (contours and objects always,
  /// grids and formulas when given those colours); otherwise grey levels of the scalar.
  bool two_colour() const { return kind == Kind::Contour || kind == Kind::Object || colours_given; }
  /// Looked up in an image file through OpenImageIO (image and contour textures).
  bool reads_image() const { return kind == Kind::Image || kind == Kind::Contour; }
};

}  // namespace barcast
