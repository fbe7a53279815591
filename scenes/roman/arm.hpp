#pragma once
/// The Panda's kinematics for the skill controllers: forward kinematics, the Jacobian of the tool
/// centre point and the IK solve, from the arm's URDF spec.
#include <Eigen/Geometry>
#include <array>

#include "systems/physics/physics.hpp"

namespace ige::roman {

/// The Panda's kinematic chain (from its URDF spec) for the controllers: forward kinematics and
/// the geometric Jacobian of the tool centre point.
class ArmModel {
 public:
  ArmModel() = default;
  explicit ArmModel(const physics::MultiBodySpec& panda);
  /// Link indices in the spec: the seven arm joints, the hand, the two fingers.
  std::array<int, 7> joint_link{};
  int hand_link = -1;
  std::array<int, 2> finger_link{};
  std::array<float, 7> lower{}, upper{}, max_velocity{};
  Eigen::Isometry3f base = Eigen::Isometry3f::Identity();

  /// TCP pose for joint positions q.
  Eigen::Isometry3f tcp(const float q[7]) const;
  /// TCP pose and the 6 x 7 Jacobian (linear rows first) for joint positions q.
  void jacobian(const float q[7], Eigen::Isometry3f& tcp_out, Eigen::Matrix<float, 6, 7>& j) const;
  /// Joint positions putting the TCP at `pos` with the gripper pointing down at `yaw`
  /// (damped least squares from `q_seed`); returns the remaining position error (m).
  float solve(const Eigen::Vector3f& pos, float yaw, const float q_seed[7], float q_out[7]) const;

 private:
  struct Joint {
    Eigen::Isometry3f origin;  // in the previous chain frame
    Eigen::Vector3f axis;
  };
  std::array<Joint, 7> joints_{};
  Eigen::Isometry3f flange_to_tcp_ = Eigen::Isometry3f::Identity();
};

/// The gripper pointing down (hand z = world -z), turned by `yaw` about world z.
Eigen::Matrix3f down_orientation(float yaw);

/// The Panda's "ready" posture, the seed of every IK solve.
inline constexpr float kArmReady[7] = {0.0f, -0.785f, 0.0f, -2.356f, 0.0f, 1.571f, 0.785f};

}  // namespace ige::roman
