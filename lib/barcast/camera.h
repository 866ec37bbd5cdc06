#pragma once
/// Cameras and the projective map between world space and work space M.
///
/// M is the cube [-1,1]^3: x to the right, y up, the screen (near plane) at z = -1 and the far plane
/// at z = +1. Every pixel's ray is the line (x, y) = const in M, so bars are axis-aligned boxes. The
/// map M -> world is homogeneous, X = N(m) / W(m), with W > 0 throughout the cube.
#include <cmath>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "lanes2.h"

namespace barcast {

struct Camera {
  enum class Type { Perspective, Orthographic } type = Type::Perspective;
  glm::dvec3 position{0, 0, 5};
  glm::dvec3 look_at{0, 0, 0};
  glm::dvec3 up{0, 1, 0};
  double fov_y = 40;   ///< perspective: vertical field of view, degrees
  /// Perspective alternative to fov_y, as in Houdini: focal length and horizontal aperture (film
  /// width) in mm; used when focal > 0, against the aspect ratio of the image actually rendered.
  double focal = 0, aperture = 41.4214;
  double height = 2;   ///< orthographic: height of the view in world units (width follows the aspect)
  double near = 0.1;   ///< distance of the near plane along the view direction
  double far = 100;    ///< distance of the far plane along the view direction
};

/// A camera fixed to an image size: the maps that the renderer and the tests share.
class View {
 public:
  View(const Camera& cam, int width, int height);

  const Camera& camera() const { return cam_; }
  int width() const { return width_; }
  int height() const { return height_; }
  bool perspective() const { return cam_.type == Camera::Type::Perspective; }

  /// Homogeneous M -> world: world = (H m).xyz / (H m).w for m = (x, y, z, 1).
  const glm::dmat4& m_to_world() const { return h_; }
  /// Camera space -> world, affine.
  const glm::dmat4& camera_to_world() const { return cam_to_world_; }
  /// Perspective: M's point (x, y, z) is the camera-space point camera_direction(x, y) times its
  /// eye depth, distance_on(1, z).
  glm::dvec3 camera_direction(double x, double y) const { return {x * tan_x_, y * tan_y_, -1}; }
  /// World -> camera space (camera at the origin looking down -z, y up), affine.
  glm::dmat4 world_to_camera() const;
  /// M coordinates of the centre of pixel (i, j); row 0 is the top of the image.
  /// (By the reciprocal: identical to dividing for power-of-two sizes, within an ulp otherwise, and
  /// the same everywhere a pixel's ray is formed.)
  double pixel_x(double i) const { return -1 + (2 * i + 1) * inv_width_; }
  double pixel_y(double j) const { return 1 - (2 * j + 1) * inv_height_; }

  glm::dvec3 to_world(double x, double y, double z) const {
    glm::dvec4 p = h_ * glm::dvec4(x, y, z, 1);
    return perspective() ? glm::dvec3(p) / p.w : glm::dvec3(p);  // orthographic: w is exactly 1
  }

  /// The world ray of a pixel centre: origin on the near plane, unit direction.
  void pixel_ray(int i, int j, glm::dvec3& origin, glm::dvec3& dir) const;
  /// Distance along the pixel ray, as written to the Z channel: from the eye for perspective, from the
  /// camera plane for orthographic. `len` is the length of the ray's camera-space direction per unit of
  /// view depth (1 on the axis), see depth_scale.
  double distance(double x, double y, double z) const { return distance_on(perspective() ? ray_length(x, y) : 1, z); }
  /// distance() on the ray whose ray_length() is `len` (ignored in orthographic views): for code
  /// that asks one ray many times.
  double distance_on(double len, double z) const {
    const double n = cam_.near, f = cam_.far;
    if (perspective()) return len * 2 * f * n / ((f + n) - z * (f - n));
    return n + (z + 1) / 2 * (f - n);
  }
  /// Length of the camera-space ray direction per unit of view depth (1 on the axis).
  double ray_length(double x, double y) const {
    return std::sqrt(1 + (x * tan_x_) * (x * tan_x_) + (y * tan_y_) * (y * tan_y_));
  }
  /// to_world() and distance() of two points at once, lane by lane the same operations (bit for
  /// bit the same values): p[0..2] are the world coordinates.
  void to_world2(Lanes2 x, Lanes2 y, Lanes2 z, Lanes2 p[3], Lanes2& distance) const {
    // glm's matrix times vector: (m0 x + m1 y) + (m2 z + m3).
    for (int a = 0; a < 3; ++a) p[a] = (h_[0][a] * x + h_[1][a] * y) + (h_[2][a] * z + h_[3][a]);
    const double n = cam_.near, f = cam_.far;
    if (!perspective()) {
      distance = n + (z + 1.0) / 2.0 * (f - n);
      return;
    }
    const Lanes2 w = (h_[0][3] * x + h_[1][3] * y) + (h_[2][3] * z + h_[3][3]);
    for (int a = 0; a < 3; ++a) p[a] = p[a] / w;
    const Lanes2 len = sqrt2(1.0 + (x * tan_x_) * (x * tan_x_) + (y * tan_y_) * (y * tan_y_));
    distance = len * 2.0 * f * n / ((f + n) - z * (f - n));
  }
  /// Inverse of distance(): the M depth at which the pixel ray (x, y) is `dist` away.
  double z_at_distance(double x, double y, double dist) const {
    return z_at_distance_on(perspective() ? ray_length(x, y) : 1, dist);
  }
  /// z_at_distance() on the ray whose ray_length() is `len`, as distance_on().
  double z_at_distance_on(double len, double dist) const;
  /// Derivative of distance() with respect to z in M at (x, y, z): converts world tolerances to M depth.
  double distance_per_z(double x, double y, double z) const;

 private:
  Camera cam_;
  int width_, height_;
  double inv_width_, inv_height_;
  double tan_x_, tan_y_, half_w_, half_h_;
  glm::dmat4 cam_to_world_{1.0}, h_{1.0};
};

}  // namespace barcast
