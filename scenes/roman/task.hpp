#pragma once
/// The ROMAN task: the skills' and OI states' names, the physics indices every part of the scene
/// shares, the OI states read off the physics, reward and termination, the start layout of each
/// task case, and the oracle policy. Nothing here draws noise: the task is judged on true state.
#include <cstdint>
#include <string>
#include <vector>

#include "components/physics.hpp"
#include "engine/vecenv.hpp"
#include "scenes/roman/components.hpp"
#include "scenes/roman/lab.hpp"
#include "systems/llm/rules.hpp"

namespace ige::roman {

inline constexpr int kNumSkills = 7;
enum Skill { kPull, kPickDrop, kRotateOpen, kPickPlace, kPickInsert, kPush, kButton };
const char* skill_name(int skill);
/// The OI state names, in comp::ObjectsOfInterest order.
inline constexpr int kNumOi = 7;
const char* oi_name(int k);
/// OI state k (0..6, kNumOi order) by name, not by pointer arithmetic over the struct.
uint8_t oi_bit(const comp::ObjectsOfInterest& oi, int k);
int oi_count(const comp::ObjectsOfInterest& oi);

/// Physics indices (PhysicsWorlds numbering) of what the scene's systems touch.
struct LabIds {
  int arm_joint[7] = {}, finger_joint[2] = {}, hand_body = 0, finger_body[2] = {};
  int drawer_joint = 0, door_joint = 0, button_joint = 0;
  int drawer_body = 0, door_body = 0, button_body = 0;
  int cover_body = 0, vial_body = 0, rack_body = 0;
};
LabIds lab_ids(const Lab& lab, const physics::PhysicsWorlds& phys);

/// The true OI states from one env's body poses, joint states, the body its grasp holds (-1 none)
/// and the hand; button_pressed is latched, so it is kept from `oi`.
void compute_oi(const LabIds& ids, const comp::Pose* poses, const comp::JointState* joints,
                int held_body, const comp::HandState& hand, comp::ObjectsOfInterest& oi);

/// Whether the case's goal is reached in this (true) state: its whole chain done and, in case 7,
/// the hand home. Every sub-task counts, also those the case starts with done.
bool task_success(const comp::ObjectsOfInterest& oi, int case_id);

/// Partial progress in this (true) state: the share of case `case_id`'s sub-goals reached. Its
/// sub-goals are its c sub-tasks (the last c of the chain; those the case starts with are not its
/// own) and, in case 7, the hand home once all seven are done (so 1 exactly when task_success).
double task_progress(const comp::ObjectsOfInterest& oi, int case_id);

/// Reward and termination of a decision: +1 once the case's chain is done (case 7: and the hand
/// home), plus 0.1 per newly done sub-task with `dense`. Updates `tp`.
float task_reward(const comp::ObjectsOfInterest& oi, bool dense, comp::TaskProgress& tp,
                  bool& success);

/// Puts env `env`'s objects where task case `case_id` starts (its earlier sub-tasks done).
void apply_case_layout(physics::PhysicsWorlds& phys, const Lab& lab, const LabIds& ids, int env,
                       int case_id);

/// The 41 observation labels (roman_env.hpp lists the layout).
std::vector<std::string> observation_labels();
/// The task's goal for the LLM's system prompt (phi's context).
std::string task_goal(int case_id, double episode_s);

/// The skill ROMAN's task needs next in this state (the oracle policy, from true OI states): the
/// first sub-task of the chain that is not done, then Button again (which returns home).
int oracle_action(const comp::ObjectsOfInterest& oi);

/// The offline rater's rules for case `case_id` (SceneInfo::rules), read from the env's
/// state_text: 1 for the skill of the case's first unfinished sub-task, 0 for the others (an
/// earlier sub-task undone while the case's are done: its skill; all done: Button, whose plan
/// ends at home, as the oracle).
llm::TaskRules task_rules(int case_id);

}  // namespace ige::roman
