#include "scenes/roman/perception.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "engine/error.hpp"
#ifdef IGE_ROMAN_VISION
#include "systems/vision/vision.hpp"
#endif

namespace ige::roman {

using comp::kNumPerceived;
namespace L = layout;

void perceived_anchors(const LabIds& ids, Anchor out[kNumPerceived]) {
  // The grasp point of each: the vial's and the rack's frame origin (its centre, the base plate's
  // centre), the cover's centre, the two handle bars, the top of the button's cap.
  out[kPVial] = Anchor{ids.vial_body, {0, 0, 0}};
  out[kPRack] = Anchor{ids.rack_body, {0, 0, 0}};
  out[kPDrawerHandle] =
      Anchor{ids.drawer_body,
             {L::kDrawerHandleLocal[0], L::kDrawerHandleLocal[1], L::kDrawerHandleLocal[2]}};
  out[kPBoxCover] = Anchor{ids.cover_body, {0, 0, 0}};
  out[kPDoorHandle] = Anchor{
      ids.door_body, {L::kDoorHandleLocal[0], L::kDoorHandleLocal[1], L::kDoorHandleLocal[2]}};
  out[kPButton] = Anchor{ids.button_body, {0, 0, L::kButtonCapTop}};
}

void anchor_positions(const Anchor* anchors, const comp::Pose* poses, float out[kNumPerceived][3]) {
  for (int o = 0; o < kNumPerceived; ++o) {
    const comp::Pose& p = poses[anchors[o].body];
    const float* l = anchors[o].local;
    Eigen::Quaternionf q(p.quat[3], p.quat[0], p.quat[1], p.quat[2]);
    Eigen::Vector3f w =
        Eigen::Vector3f(p.pos[0], p.pos[1], p.pos[2]) + q * Eigen::Vector3f(l[0], l[1], l[2]);
    for (int i = 0; i < 3; ++i) out[o][i] = w[i];
  }
}

void true_visibility(const float p[kNumPerceived][3], float door_q, uint8_t out[kNumPerceived]) {
  const float* cover = p[kPBoxCover];
  const float* vial = p[kPVial];
  const float* rack = p[kPRack];
  const bool cover_out = cover[1] + 0.5f * L::kCoverHalf < L::kChestFrontY || cover[2] < 0.05f;
  const bool covered =
      std::hypot(cover[0] - vial[0], cover[1] - vial[1]) < L::kCoverHalf && cover[2] > vial[2];
  const bool vial_in_chest = vial[1] > L::kChestFrontY - 0.02f && vial[0] > 0.38f &&
                             vial[0] < 0.62f && vial[2] < L::kChestTop;
  const bool rack_in_cabinet = rack[0] > L::kCabinetX[0] && rack[0] < L::kCabinetX[1] &&
                               rack[1] > L::kCabinetY[0] && rack[1] < L::kCabinetY[1];
  out[kPVial] = !covered && !vial_in_chest;
  out[kPRack] = !rack_in_cabinet || door_q > 0.5f * L::kDoorOpen;
  out[kPDrawerHandle] = 1;
  out[kPBoxCover] = cover_out;
  out[kPDoorHandle] = 1;
  out[kPButton] = 1;
}

Camera robot_camera() {
  Camera c;
  c.eye[0] = 0.2f, c.eye[1] = 0.0f, c.eye[2] = 1.4f;
  c.target[0] = 0.5f, c.target[1] = 0.0f, c.target[2] = 0.0f;
  c.up[0] = 0.0f, c.up[1] = 0.0f, c.up[2] = 1.0f;
  c.fov_y_deg = 60.0f;
  c.far_plane = 20.0f;
  return c;
}

int camera_min_pixels(int width, int height) {
  return std::max(1, static_cast<int>(std::lround(4.0 * width * height / (160.0 * 120.0))));
}

Perceiver::Perceiver(const LabIds& ids, const SceneGeometry& geometry, int num_envs,
                     Backend backend, double sigma_cm, int width, int height)
    : ids_(ids), backend_(backend), sigma_(static_cast<float>(sigma_cm * 0.01)) {
  perceived_anchors(ids_, anchors_);
#ifdef IGE_ROMAN_VISION
  if (backend_ == Backend::kCamera) {
    // The camera decides visibility only (pixel counts); positions come from the anchors above
    // with the noise drawn in measure(), so both back ends share one anchor table and one noise.
    vision::VisionConfig vc;
    vc.camera = robot_camera();
    vc.store_images = false;
    vc.tracked_pixels_only = true;  // the same counts as the whole image, a fraction of the rays
    vc.width = width;
    vc.height = height;
    vc.min_pixels = camera_min_pixels(width, height);
    for (int p = 0; p < kNumPerceived; ++p) vc.tracked.emplace_back(perceived_name(p));
    vision_ = std::make_unique<vision::VisionSystem>(geometry, num_envs, vc);
  }
#else
  (void)geometry;
  (void)num_envs;
  (void)width;
  (void)height;
  if (backend_ == Backend::kCamera)
    throw UsageError("--perception camera: this build has no vision (Embree); use truth");
#endif
}

Perceiver::~Perceiver() = default;

void Perceiver::measure(const float truth[kNumPerceived][3], const comp::Pose* poses, int held_body,
                        comp::Perception& per, Pcg32& rng) const {
  // A jump past ~4 sigma of the estimate (plus 5 mm for what the mean has not settled) means the
  // object moved: the estimate restarts from the new measurement.
  constexpr uint16_t kMaxSamples = 64;
  const float gate = 4.0f * sigma_ + 0.005f;
  // The held object: its estimate lives in the hand's frame while held (the hand's pose is
  // proprioception, exact), starting from the world estimate it had when the grasp closed.
  int held = -1;
  for (int o = 0; o < kNumPerceived && held_body >= 0; ++o)
    if (anchors_[o].body == held_body) held = o;
  const comp::Pose& hp = poses[ids_.hand_body];
  const Eigen::Quaternionf hq(hp.quat[3], hp.quat[0], hp.quat[1], hp.quat[2]);
  const Eigen::Vector3f hx(hp.pos[0], hp.pos[1], hp.pos[2]);
  if (held != per.in_hand) {
    per.in_hand = static_cast<int8_t>(held);
    if (held >= 0) {
      const Eigen::Vector3f r =
          hq.conjugate() * (Eigen::Map<const Eigen::Vector3f>(per.pos[held]) - hx);
      for (int i = 0; i < 3; ++i) per.in_hand_rel[i] = r[i];
      // Closing fingers shift the object by millimetres: the estimate from before the grasp
      // counts as two measurements, so the ones taken in the hand soon outweigh it.
      per.samples[held] = std::min<uint16_t>(per.samples[held], 2);
    }
  }
  for (int o = 0; o < kNumPerceived; ++o) {
    float z[3];
    for (int i = 0; i < 3; ++i)
      z[i] = truth[o][i] + (sigma_ > 0 ? sigma_ * static_cast<float>(rng.normal()) : 0.0f);
    if (o == held) {
      float* rel = per.in_hand_rel;
      if (per.visible[o]) {
        const Eigen::Vector3f zl = hq.conjugate() * (Eigen::Map<const Eigen::Vector3f>(z) - hx);
        const float d = (zl - Eigen::Map<const Eigen::Vector3f>(rel)).norm();
        if (per.samples[o] == 0 || d > gate) {  // slipped in the grasp: start again
          for (int i = 0; i < 3; ++i) rel[i] = zl[i];
          per.samples[o] = 1;
        } else {
          const uint16_t n =
              std::min<uint16_t>(static_cast<uint16_t>(per.samples[o] + 1), kMaxSamples);
          for (int i = 0; i < 3; ++i) rel[i] += (zl[i] - rel[i]) / static_cast<float>(n);
          per.samples[o] = n;
        }
      }
      const Eigen::Vector3f w = hx + hq * Eigen::Map<const Eigen::Vector3f>(rel);
      for (int i = 0; i < 3; ++i) per.pos[o][i] = w[i];
      continue;
    }
    if (!per.visible[o]) continue;
    float* est = per.pos[o];
    const float d =
        std::sqrt((z[0] - est[0]) * (z[0] - est[0]) + (z[1] - est[1]) * (z[1] - est[1]) +
                  (z[2] - est[2]) * (z[2] - est[2]));
    if (per.samples[o] == 0 || d > gate) {
      std::copy(z, z + 3, est);
      per.samples[o] = 1;
      continue;
    }
    const uint16_t n = std::min<uint16_t>(static_cast<uint16_t>(per.samples[o] + 1), kMaxSamples);
    for (int i = 0; i < 3; ++i) est[i] += (z[i] - est[i]) / static_cast<float>(n);
    per.samples[o] = n;
  }
}

void Perceiver::update(int env, bool frame, const comp::Pose* poses, const comp::JointState* joints,
                       int held_body, comp::Perception& per, comp::CameraView& view,
                       Pcg32& rng) const {
  float truth[kNumPerceived][3];
  anchor_positions(anchors_, poses, truth);
  if (frame) {
#ifdef IGE_ROMAN_VISION
    if (vision_) {
      vision_->update_env(env);
      // Revision 6's stream: the draws of the old vision noise, 3 per object (see the header).
      for (int k = 0; k < 3 * kNumPerceived; ++k) (void)rng.normal();
      for (int o = 0; o < kNumPerceived; ++o) {
        view.pixels[o] = vision_->pixel_count(env, kPerceivedObject[o]);
        per.visible[o] = vision_->visible(env, kPerceivedObject[o]) ? 1 : 0;
      }
    }
#endif
    if (!vision_) true_visibility(truth, joints[ids_.door_joint].q, per.visible);
    for (int o = 0; o < kNumPerceived; ++o)
      if (per.visible[o]) std::copy(truth[o], truth[o] + 3, per.seen[o]);
    ++view.frames;
  }
  measure(truth, poses, held_body, per, rng);
}

void Perceiver::reset(int env, const comp::Pose* poses, const comp::JointState* joints,
                      comp::Perception& per, comp::CameraView& view, Pcg32& rng) const {
  per = comp::Perception{};
  view = comp::CameraView{};
  float truth[kNumPerceived][3];
  anchor_positions(anchors_, poses, truth);
  for (int o = 0; o < kNumPerceived; ++o)
    for (int i = 0; i < 3; ++i) {
      per.seen[o][i] = truth[o][i];
      per.pos[o][i] = truth[o][i] + (sigma_ > 0 ? sigma_ * static_cast<float>(rng.normal()) : 0.0f);
    }
  update(env, true, poses, joints, -1, per, view, rng);
}

double Perceiver::bytes_per_env() const {
#ifdef IGE_ROMAN_VISION
  if (vision_) return vision_->bytes_per_env();
#endif
  return 0;
}

}  // namespace ige::roman
