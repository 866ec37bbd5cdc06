#include "camera.h"

#include <cmath>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>

namespace barcast {

View::View(const Camera& cam, int width, int height)
    : cam_(cam), width_(width), height_(height), inv_width_(1.0 / width), inv_height_(1.0 / height) {
  glm::dvec3 fwd = glm::normalize(cam.look_at - cam.position);
  glm::dvec3 right = glm::normalize(glm::cross(fwd, cam.up));
  glm::dvec3 up = glm::cross(right, fwd);
  cam_to_world_[0] = glm::dvec4(right, 0);
  cam_to_world_[1] = glm::dvec4(up, 0);
  cam_to_world_[2] = glm::dvec4(-fwd, 0);
  cam_to_world_[3] = glm::dvec4(cam.position, 1);
  double aspect = double(width) / height;
  double n = cam.near, f = cam.far;
  glm::dmat4 hc(0.0);  // M -> camera space, columns are the images of x, y, z, 1
  if (perspective()) {
    if (cam.focal > 0) {
      tan_x_ = cam.aperture / (2 * cam.focal);
      tan_y_ = tan_x_ / aspect;
    } else {
      tan_y_ = std::tan(glm::radians(cam.fov_y) / 2);
      tan_x_ = tan_y_ * aspect;
    }
    // Camera point (x tan_x, y tan_y, -1) * d with 1/d = W = ((f+n) - z (f-n)) / (2 f n): the inverse
    // of the usual perspective depth map, which sends d = n to z = -1 and d = f to z = +1.
    hc[0] = {tan_x_, 0, 0, 0};
    hc[1] = {0, tan_y_, 0, 0};
    hc[2] = {0, 0, 0, -(f - n) / (2 * f * n)};
    hc[3] = {0, 0, -1, (f + n) / (2 * f * n)};
  } else {
    half_h_ = cam.height / 2;
    half_w_ = half_h_ * aspect;
    hc[0] = {half_w_, 0, 0, 0};
    hc[1] = {0, half_h_, 0, 0};
    hc[2] = {0, 0, -(f - n) / 2, 0};
    hc[3] = {0, 0, -(n + (f - n) / 2), 1};
  }
  h_ = cam_to_world_ * hc;
}


glm::dmat4 View::world_to_camera() const { return glm::inverse(cam_to_world_); }

void View::pixel_ray(int i, int j, glm::dvec3& origin, glm::dvec3& dir) const {
  double x = pixel_x(i), y = pixel_y(j);
  origin = to_world(x, y, -1);
  glm::dvec3 back = to_world(x, y, 1);
  dir = glm::normalize(back - origin);
  if (perspective()) origin = cam_.position;
}


double View::z_at_distance_on(double len, double dist) const {
  double n = cam_.near, f = cam_.far;
  if (perspective()) return ((f + n) - len * 2 * f * n / dist) / (f - n);
  return 2 * (dist - n) / (f - n) - 1;
}

double View::distance_per_z(double x, double y, double z) const {
  if (perspective()) {
    double len = ray_length(x, y);
    double n = cam_.near, f = cam_.far, den = (f + n) - z * (f - n);
    return len * 2 * f * n * (f - n) / (den * den);
  }
  return (cam_.far - cam_.near) / 2;
}

}  // namespace barcast
