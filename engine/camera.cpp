#include "engine/camera.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace ige {

void camera_basis(const Camera& c, Eigen::Vector3f& forward, Eigen::Vector3f& right,
                  Eigen::Vector3f& up) {
  const Eigen::Vector3f eye(c.eye[0], c.eye[1], c.eye[2]);
  const Eigen::Vector3f target(c.target[0], c.target[1], c.target[2]);
  const Eigen::Vector3f hint(c.up[0], c.up[1], c.up[2]);
  forward = (target - eye).normalized();
  right = forward.cross(hint);
  if (right.squaredNorm() < 1e-12f)
    right = forward.cross(std::abs(forward.z()) < 0.9f ? Eigen::Vector3f::UnitZ()
                                                       : Eigen::Vector3f::UnitY());
  right.normalize();
  up = right.cross(forward);
}

}  // namespace ige
