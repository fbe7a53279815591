#include "scenes/roman/task.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "engine/error.hpp"

namespace ige::roman {

using comp::ObjectsOfInterest;
namespace L = layout;

const char* skill_name(int skill) {
  static const char* kNames[kNumSkills] = {"Pull",       "PickDrop", "RotateOpen", "PickPlace",
                                           "PickInsert", "Push",     "Button"};
  return skill >= 0 && skill < kNumSkills ? kNames[skill] : "none";
}

const char* oi_name(int k) {
  static const char* kNames[kNumOi] = {"drawer_open",   "cover_removed", "door_open",
                                       "rack_placed",   "vial_in_rack",  "rack_on_conveyor",
                                       "button_pressed"};
  return k >= 0 && k < kNumOi ? kNames[k] : "?";
}

uint8_t oi_bit(const ObjectsOfInterest& oi, int k) {
  switch (k) {
    case 0:
      return oi.drawer_open;
    case 1:
      return oi.cover_removed;
    case 2:
      return oi.door_open;
    case 3:
      return oi.rack_placed;
    case 4:
      return oi.vial_in_rack;
    case 5:
      return oi.rack_on_conveyor;
    case 6:
      return oi.button_pressed;
    default:
      IGE_ASSERT(false, "OI index in 0..6");
      return 0;
  }
}

int oi_count(const ObjectsOfInterest& oi) {
  int n = 0;
  for (int k = 0; k < kNumOi; ++k) n += oi_bit(oi, k) != 0;
  return n;
}

LabIds lab_ids(const Lab& lab, const physics::PhysicsWorlds& phys) {
  LabIds d;
  for (int i = 0; i < 7; ++i)
    d.arm_joint[i] = phys.joint_index(lab.panda, lab.arm.joint_link[static_cast<size_t>(i)]);
  for (int i = 0; i < 2; ++i) {
    d.finger_joint[i] = phys.joint_index(lab.panda, lab.arm.finger_link[static_cast<size_t>(i)]);
    d.finger_body[i] = phys.body_index(lab.panda, lab.arm.finger_link[static_cast<size_t>(i)]);
  }
  d.hand_body = phys.body_index(lab.panda, lab.arm.hand_link);
  d.drawer_joint = phys.joint_index(lab.drawer, 0);
  d.door_joint = phys.joint_index(lab.door, 0);
  d.button_joint = phys.joint_index(lab.button, 0);
  d.drawer_body = phys.body_index(lab.drawer, 0);
  d.door_body = phys.body_index(lab.door, 0);
  d.button_body = phys.body_index(lab.button, 0);
  d.cover_body = phys.rigid_body_index(lab.cover_rb);
  d.vial_body = phys.rigid_body_index(lab.vial_rb);
  d.rack_body = phys.rigid_body_index(lab.rack_rb);
  return d;
}

namespace {
float dist_xy(const float* a, const float* b) {
  return std::hypot(a[0] - b[0], a[1] - b[1]);
}
}  // namespace

void compute_oi(const LabIds& ids, const comp::Pose* poses, const comp::JointState* joints,
                int held, const comp::HandState& hand, ObjectsOfInterest& oi) {
  const float* cover = poses[ids.cover_body].pos;
  const float* vial = poses[ids.vial_body].pos;
  const comp::Pose& rp = poses[ids.rack_body];
  const float* rack = rp.pos;
  const float dq = joints[ids.drawer_joint].q;
  const float box[2] = {L::kDrawerOrigin[0] + L::kBoxLocal[0],
                        L::kDrawerOrigin[1] + L::kBoxLocal[1] - dq};
  oi.drawer_open = dq >= 0.95f * L::kDrawerTravel;
  oi.cover_removed = dist_xy(cover, box) > 0.1f && cover[2] < 0.05f && held != ids.cover_body;
  oi.door_open = joints[ids.door_joint].q >= 0.85f * L::kDoorOpen;
  const bool on_belt = rack[0] > L::kBelt[0] + 0.01f && rack[0] < L::kBelt[1] - 0.01f &&
                       rack[1] > L::kBelt[2] + 0.01f && rack[1] < L::kBelt[3] - 0.01f &&
                       rack[2] < 0.03f;
  oi.rack_on_conveyor = on_belt && held != ids.rack_body;
  // Placed: at the rack location, or further along the push line towards and onto the belt.
  const bool on_push_line = std::abs(rack[1] - L::kRackLocation[1]) < 0.04f &&
                            rack[0] > L::kRackLocation[0] - 0.04f && rack[0] < L::kBelt[1];
  oi.rack_placed = held != ids.rack_body && rack[2] < 0.03f &&
                   (dist_xy(rack, L::kRackLocation) < 0.04f || on_push_line || on_belt);
  Eigen::Quaternionf rq(rp.quat[3], rp.quat[0], rp.quat[1], rp.quat[2]);
  Eigen::Vector3f hole = Eigen::Vector3f(rack[0], rack[1], rack[2]) +
                         rq * Eigen::Vector3f(L::kRackHole[0], L::kRackHole[1], 0);
  oi.vial_in_rack = held != ids.vial_body &&
                    std::hypot(vial[0] - hole[0], vial[1] - hole[1]) < 0.012f &&
                    vial[2] < rack[2] + 0.06f && vial[2] > rack[2];
  oi.home = hand.start_distance < 0.05f;
}

bool task_success(const ObjectsOfInterest& oi, int case_id) {
  return oi_count(oi) == kNumOi && (case_id != 7 || oi.home);
}

double task_progress(const ObjectsOfInterest& oi, int case_id) {
  const int first = std::clamp(kNumOi - case_id, 0, kNumOi - 1);
  int goals = kNumOi - first, reached = 0;
  for (int k = first; k < kNumOi; ++k) reached += oi_bit(oi, k) ? 1 : 0;
  if (case_id == 7) {
    goals += 1;
    reached += oi_count(oi) == kNumOi && oi.home ? 1 : 0;
  }
  return static_cast<double>(reached) / goals;
}

float task_reward(const ObjectsOfInterest& oi, bool dense, comp::TaskProgress& tp, bool& success) {
  const int done = oi_count(oi);
  success = task_success(oi, tp.case_id);
  float r = success ? 1.0f : 0.0f;
  if (dense) r += 0.1f * (static_cast<float>(done) - tp.progress);
  tp.progress = static_cast<float>(done);
  tp.success = success;
  return r;
}

void apply_case_layout(physics::PhysicsWorlds& phys, const Lab& lab, const LabIds& ids, int env,
                       int case_id) {
  const int done = 7 - case_id;  // sub-tasks done before the case's first skill
  const float dq = done >= 1 ? L::kDrawerTravel : 0.0f;
  phys.set_joint_position(env, ids.drawer_joint, dq);
  phys.set_joint_position(env, ids.door_joint, done >= 3 ? L::kDoorOpen : 0.0f);
  const float ident[4] = {0, 0, 0, 1};
  const float bx = L::kDrawerOrigin[0] + L::kBoxLocal[0],
              by = L::kDrawerOrigin[1] + L::kBoxLocal[1] - dq;
  float cover[3] = {bx, by, L::kBoxWallTop + L::kCoverThick};
  if (done >= 2) {
    cover[0] = L::kUnpack[0];
    cover[1] = L::kUnpack[1];
    cover[2] = L::kCoverThick;
  }
  phys.set_body_pose(env, lab.cover_rb, cover, ident);
  float rack[3] = {L::kRackStart[0], L::kRackStart[1], L::kRackStart[2]};
  if (done >= 6) {
    rack[0] = L::kPushTarget[0];
    rack[1] = L::kPushTarget[1];
  } else if (done >= 4) {
    rack[0] = L::kRackLocation[0];
    rack[1] = L::kRackLocation[1];
  }
  phys.set_body_pose(env, lab.rack_rb, rack, ident);
  float vial[3] = {bx, by, 0.015f + L::kVialHalf + 0.001f};
  if (done >= 5) {
    vial[0] = rack[0] + L::kRackHole[0];
    vial[1] = rack[1] + L::kRackHole[1];
    vial[2] = rack[2] + 0.005f + L::kVialHalf + 0.001f;
  }
  phys.set_body_pose(env, lab.vial_rb, vial, ident);
}

std::vector<std::string> observation_labels() {
  std::vector<std::string> labels = {"hand_x",  "hand_y",  "hand_z",         "hand_vx",
                                     "hand_vy", "hand_vz", "finger_force_l", "finger_force_r"};
  for (const char* o : {"drawer_handle", "box_cover", "door_handle", "rack", "vial", "button"})
    for (const char* a : {"_x", "_y", "_z"}) labels.push_back(std::string(o) + a);
  labels.push_back("button_flag");
  labels.push_back("start_distance");
  for (int k = 0; k < kNumOi; ++k) labels.emplace_back(oi_name(k));
  for (int p = 0; p < comp::kNumPerceived; ++p)
    labels.push_back(std::string("visible_") + perceived_name(p));
  return labels;
}

std::string task_goal(int case_id, double episode_s) {
  return "You control a Franka Panda robot arm in a laboratory by choosing one of seven skills "
         "each "
         "second: Pull (pull the drawer open by its handle), PickDrop (pick the box cover and drop "
         "it at the unpack location), RotateOpen (open the cabinet door by its handle), PickPlace "
         "(take the rack out of the cabinet to the rack location), PickInsert (pick the vial and "
         "insert it into the rack), Push (push the rack onto the conveyor belt), Button (press the "
         "button that starts the conveyor, then return the hand to its start). The vial lies in a "
         "box with a cover, the box is inside the shut drawer, and the rack stands in a cabinet "
         "behind a closed door, so the order matters: the drawer must be open before the cover can "
         "be removed, the cover removed before the vial can be picked, the door open before the "
         "rack "
         "can be taken, the rack placed before the vial can be inserted, the vial in the rack "
         "before "
         "the rack is pushed onto the conveyor, and the rack on the conveyor before the button is "
         "pressed. Task case " +
         std::to_string(case_id) +
         (case_id == 7 ? " needs the whole sequence and the hand back at its start."
                       : " starts with the earlier sub-tasks already done.") +
         " Success (+1) comes only when the whole sequence is done; an episode lasts at most " +
         std::to_string(static_cast<int>(episode_s)) + " s.";
}

int oracle_action(const ObjectsOfInterest& oi) {
  for (int k = 0; k < kNumOi; ++k)
    if (!oi_bit(oi, k)) return k;
  return kButton;  // all done: Button's plan ends at home
}

llm::TaskRules task_rules(int case_id) {
  // Case c runs the last c skills; the earlier sub-tasks are done at the start and are not the
  // agent's business, even if a skill disturbs them.
  const int first = std::clamp(kNumOi - case_id, 0, kNumOi - 1);
  return [first](const std::string& state, const std::vector<std::string>& actions) {
    llm::RuleAnswer a;
    int next = -1, any = -1;
    for (int k = 0; k < kNumOi; ++k) {
      const std::string tok = std::string(oi_name(k)) + "=";
      const size_t i = state.find(tok);
      if (i == std::string::npos) {
        a.error = std::string("the ROMAN state text has no ") + oi_name(k);
        return a;
      }
      const bool done = state.compare(i + tok.size(), 4, "true") == 0;
      if (!done && next < 0 && k >= first) next = k;
      if (!done && any < 0) any = k;
    }
    if (next < 0 && any >= 0) {
      next = any;
      a.reasoning = std::string("The case's sub-tasks are done, but ") + oi_name(next) +
                    " was undone; the " + skill_name(next) + " skill does it again.";
    } else if (next < 0) {
      next = kButton;
      a.reasoning =
          "Every sub-task is done; the episode ends once the hand is back at its start, which "
          "the Button skill's plan ends with.";
    } else {
      a.reasoning = std::string("The first unfinished sub-task is ") + oi_name(next) +
                    ", which the " + skill_name(next) + " skill does.";
    }
    // Plausible mistakes: the skill of a later sub-task, or one whose object the camera shows.
    static const char* kSkillObject[kNumSkills] = {
        "drawer_handle", "box_cover", "door_handle", "rack", "vial", "rack", "button"};
    const size_t vis = state.find("visible=");
    std::string shown = ",";  // appended, not "," + ...: GCC 12 warns -Wrestrict (bug 105329)
    if (vis != std::string::npos)
      shown += state.substr(vis + 8, state.find_first_of(". ", vis) - vis - 8);
    shown += ",";
    auto visible = [&](const char* obj) {
      return shown.find(std::string(",") + obj + ",") != std::string::npos;
    };
    // The systematic model's misconception: the next sub-task read as done (its skill and the
    // following one swapped in order), so the skill after it rated best; for the last sub-task,
    // the one before it. None once the case's sub-tasks are done.
    const bool all_done = next == kButton && any < 0;
    const int misread_skill = all_done ? -1 : (next + 1 < kNumSkills ? next + 1 : next - 1);
    for (const auto& name : actions) {
      int k = -1;
      for (int j = 0; j < kNumSkills; ++j)
        if (name == skill_name(j)) k = j;
      if (k < 0) a.error = "unknown ROMAN skill '" + name + "'";
      if (k >= 0 && k != next && (k > next || visible(kSkillObject[k])))
        a.plausible_wrong.push_back(static_cast<int>(a.ratings.size()));
      if (k >= 0 && k == misread_skill) a.misread = static_cast<int>(a.ratings.size());
      a.ratings.push_back(k == next ? 1.0f : 0.0f);
    }
    // Its features: the OI states and what is visible (phi(s) without the hand, which the
    // dictionary's key does not hold either); its place: the region of its next sub-task (the
    // case's c sub-tasks, then all done), states of one region spread over it by their key.
    const size_t hand = state.find(". Hand position");
    a.key = "roman " + state.substr(0, hand);
    const int regions = kNumOi - first + 1;
    const int region = all_done ? regions - 1 : std::clamp(next - first, 0, regions - 2);
    uint64_t h = 1469598103934665603ull;  // FNV-1a of the key
    for (unsigned char ch : a.key) h = (h ^ ch) * 1099511628211ull;
    a.position = (region + static_cast<double>(h >> 11) * 0x1.0p-53) / regions;
    a.feature_name = "subtasks_done";
    int done = 0;
    for (int k = first; k < kNumOi; ++k)
      done += state.find(std::string(oi_name(k)) + "=true") != std::string::npos ? 1 : 0;
    a.feature_value = done;
    return a;
  };
}

}  // namespace ige::roman
