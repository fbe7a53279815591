#pragma once
/// What the robot perceives (ROMAN.md, Noise): one anchor table (the point of each perceived
/// object the skills aim at), two back ends for visibility (the Embree ray-cast camera of
/// systems/vision, or the ground-truth rule below), and one place where the skills' perception
/// noise is drawn. Each update measures every visible object's anchor with N(0, sigma) noise per
/// axis and folds it into that object's estimate: a running mean while the object stays put
/// (independent noise averages out over frames), restarted when a measurement jumps past the
/// noise (the object moved). Unseen objects keep their estimate. The object the hand holds is
/// filtered in the hand's frame instead, so its estimate goes on averaging while it is carried
/// and follows the hand when the camera cannot see it.
///
/// The gating network's exteroceptive state is apart from the skills' estimates: the true position
/// at the last frame that showed each object (Perception::seen). Its own noise (--noise-cm) is not
/// drawn here: the env adds it to the observation only (roman_env.cpp), so it never reaches the
/// skills, and the skills' noise never reaches the observation.
#include <memory>

#include "components/physics.hpp"
#include "engine/camera.hpp"
#include "engine/geometry.hpp"
#include "engine/rng.hpp"
#include "scenes/roman/components.hpp"
#include "scenes/roman/task.hpp"

namespace ige::vision {
class VisionSystem;
}

namespace ige::roman {

/// A perceived object's anchor: a point fixed in one body's link frame.
struct Anchor {
  int body = 0;
  float local[3] = {0, 0, 0};
};
/// The anchors of the six perceived objects (comp::Perception order).
void perceived_anchors(const LabIds& ids, Anchor out[comp::kNumPerceived]);
/// Their true world positions in one env's body poses.
void anchor_positions(const Anchor* anchors, const comp::Pose* poses,
                      float out[comp::kNumPerceived][3]);
/// The ground-truth visibility rule (the camera's stand-in): the box and what is in it cannot be
/// seen inside the chest, the vial not under the cover, the rack not in the cabinet behind a door
/// less than half open.
void true_visibility(const float pos[comp::kNumPerceived][3], float door_q,
                     uint8_t out[comp::kNumPerceived]);

enum class Backend { kCamera, kTruth };

/// The robot's camera (the camera back end's view): from 1.4 m above a point just in front of
/// the robot's base (at the origin on the table top, x forward, z up) down to the middle of the
/// table, a 60 degree vertical field of view that takes in chest, drawer, cabinet, conveyor and
/// button at once; rays reach 20 m.
Camera robot_camera();

/// The camera sees an object from this many of its pixels: 4 at 160 x 120, scaled with the
/// image's area, at least 1.
int camera_min_pixels(int width, int height);

class Perceiver {
 public:
  /// `geometry` (for the camera) must outlive the perceiver. `sigma_cm`: the skills' noise;
  /// `width` x `height`: the camera's image (visible from camera_min_pixels of an object's).
  Perceiver(const LabIds& ids, const SceneGeometry& geometry, int num_envs, Backend backend,
            double sigma_cm, int width, int height);
  ~Perceiver();
  Perceiver(const Perceiver&) = delete;
  Perceiver& operator=(const Perceiver&) = delete;

  Backend backend() const { return backend_; }
  const Anchor* anchors() const { return anchors_; }

  /// One perception update of env `env` from its poses and joints: a camera frame when `frame`
  /// (else the last frame's visibility stands), then a measurement of every visible object. A
  /// camera frame first draws 3 normals per perceived object from `rng` and drops them: the
  /// vision system used to draw them for a position noise this scene set to 0 (vision has no
  /// noise now); without them every camera run's stream, so its numbers, would change (revision 6
  /// keeps them).
  /// `held_body`: the body the hand holds (physics body index), -1 none.
  void update(int env, bool frame, const comp::Pose* poses, const comp::JointState* joints,
              int held_body, comp::Perception& per, comp::CameraView& view, Pcg32& rng) const;
  /// At an env's reset: every estimate from the lab's map (true anchors plus one draw of noise,
  /// 0 samples, so the first measurement replaces it), then one update with a frame.
  void reset(int env, const comp::Pose* poses, const comp::JointState* joints,
             comp::Perception& per, comp::CameraView& view, Pcg32& rng) const;

  /// The camera system, or null on the ground-truth back end.
  const vision::VisionSystem* vision() const { return vision_.get(); }
  double bytes_per_env() const;

 private:
  void measure(const float truth[comp::kNumPerceived][3], const comp::Pose* poses, int held_body,
               comp::Perception& per, Pcg32& rng) const;

  LabIds ids_;
  Anchor anchors_[comp::kNumPerceived];
  Backend backend_;
  float sigma_;  // metres
  std::unique_ptr<vision::VisionSystem> vision_;
};

}  // namespace ige::roman
