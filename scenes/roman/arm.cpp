#include "scenes/roman/arm.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "engine/error.hpp"
#include "scenes/roman/lab.hpp"  // layout::kTcp

namespace ige::roman {

using physics::JointType;
using physics::LinkSpec;
using physics::MultiBodySpec;

Eigen::Matrix3f down_orientation(float yaw) {
  return (Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitZ()) *
          Eigen::AngleAxisf(3.14159265f, Eigen::Vector3f::UnitX()))
      .toRotationMatrix();
}

ArmModel::ArmModel(const MultiBodySpec& panda) {
  auto find = [&](const std::string& name) {
    for (size_t i = 0; i < panda.links.size(); ++i)
      if (panda.links[i].name == name) return static_cast<int>(i);
    throw UsageError("--urdf: the robot has no link '" + name + "' (a Panda URDF is expected)");
  };
  for (int i = 0; i < 7; ++i)
    joint_link[static_cast<size_t>(i)] = find("panda_link" + std::to_string(i + 1));
  hand_link = find("panda_hand");
  finger_link[0] = find("panda_leftfinger");
  finger_link[1] = find("panda_rightfinger");
  auto origin = [](const LinkSpec& l) {
    Eigen::Isometry3f t = Eigen::Isometry3f::Identity();
    t.translate(Eigen::Vector3f(l.origin_pos[0], l.origin_pos[1], l.origin_pos[2]));
    t.rotate(
        Eigen::Quaternionf(l.origin_quat[3], l.origin_quat[0], l.origin_quat[1], l.origin_quat[2]));
    return t;
  };
  for (int i = 0; i < 7; ++i) {
    const LinkSpec& l = panda.links[static_cast<size_t>(joint_link[static_cast<size_t>(i)])];
    if (l.joint != JointType::kRevolute ||
        l.parent != (i == 0 ? -1 : joint_link[static_cast<size_t>(i - 1)]))
      throw UsageError("--urdf: panda_link" + std::to_string(i + 1) +
                       " must hang on a revolute joint from the previous arm link");
    joints_[static_cast<size_t>(i)].origin = origin(l);
    joints_[static_cast<size_t>(i)].axis =
        Eigen::Vector3f(l.axis[0], l.axis[1], l.axis[2]).normalized();
    lower[static_cast<size_t>(i)] = l.lower;
    upper[static_cast<size_t>(i)] = l.upper;
    max_velocity[static_cast<size_t>(i)] = l.max_velocity > 0 ? l.max_velocity : 2.0f;
  }
  const LinkSpec& hand = panda.links[static_cast<size_t>(hand_link)];
  if (hand.parent != joint_link[6]) throw UsageError("--urdf: panda_hand must hang on panda_link7");
  flange_to_tcp_ = origin(hand);
  flange_to_tcp_.translate(Eigen::Vector3f(0, 0, layout::kTcp));
  base = Eigen::Isometry3f::Identity();
  base.translate(Eigen::Vector3f(panda.base_pos[0], panda.base_pos[1], panda.base_pos[2]));
}

Eigen::Isometry3f ArmModel::tcp(const float q[7]) const {
  Eigen::Isometry3f t = base;
  for (int i = 0; i < 7; ++i) {
    const Joint& jt = joints_[static_cast<size_t>(i)];
    t = t * jt.origin * Eigen::AngleAxisf(q[i], jt.axis);
  }
  return t * flange_to_tcp_;
}

void ArmModel::jacobian(const float q[7], Eigen::Isometry3f& tcp_out,
                        Eigen::Matrix<float, 6, 7>& j) const {
  Eigen::Vector3f z[7], p[7];
  Eigen::Isometry3f t = base;
  for (int i = 0; i < 7; ++i) {
    const Joint& jt = joints_[static_cast<size_t>(i)];
    t = t * jt.origin;
    z[i] = t.linear() * jt.axis;
    p[i] = t.translation();
    t = t * Eigen::AngleAxisf(q[i], jt.axis);
  }
  tcp_out = t * flange_to_tcp_;
  const Eigen::Vector3f pe = tcp_out.translation();
  for (int i = 0; i < 7; ++i) {
    j.block<3, 1>(0, i) = z[i].cross(pe - p[i]);
    j.block<3, 1>(3, i) = z[i];
  }
}

float ArmModel::solve(const Eigen::Vector3f& pos, float yaw, const float q_seed[7],
                      float q_out[7]) const {
  const Eigen::Matrix3f rd = down_orientation(yaw);
  float q[7];
  for (int i = 0; i < 7; ++i) q[i] = q_seed[i];
  Eigen::Isometry3f t;
  Eigen::Matrix<float, 6, 7> j;
  float err = 1e9f;
  for (int it = 0; it < 300; ++it) {
    jacobian(q, t, j);
    Eigen::Matrix<float, 6, 1> e;
    e.head<3>() = pos - t.translation();
    Eigen::AngleAxisf aa(rd * t.linear().transpose());
    e.tail<3>() = aa.angle() * aa.axis();
    err = e.head<3>().norm();
    if (err < 1e-4f && aa.angle() < 1e-3f) break;
    Eigen::Matrix<float, 6, 6> a = j * j.transpose();
    a.diagonal().array() += 0.01f;
    Eigen::Matrix<float, 7, 1> dq = j.transpose() * a.ldlt().solve(e);
    for (int i = 0; i < 7; ++i)
      q[i] = std::clamp(q[i] + dq(i), lower[static_cast<size_t>(i)] + 0.02f,
                        upper[static_cast<size_t>(i)] - 0.02f);
  }
  for (int i = 0; i < 7; ++i) q_out[i] = q[i];
  return err;
}

}  // namespace ige::roman
