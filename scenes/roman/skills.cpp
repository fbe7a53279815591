#include "scenes/roman/skills.hpp"

#include <algorithm>
#include <cmath>

#include "engine/error.hpp"
#include "scenes/roman/lab.hpp"
#include "scenes/roman/task.hpp"

namespace ige::roman {
namespace {

using comp::PhaseKind;

struct Planner {
  comp::SkillState& s;
  float yaw = 0;
  uint8_t rel = 0;  // the next waypoints follow tracked[rel - 1]'s estimate (0: fixed)
  float last[3] = {0, 0, 0};
  void move(float x, float y, float z, float speed) { add(PhaseKind::kMove, x, y, z, speed); }
  void grasp() { add(PhaseKind::kGrasp, last[0], last[1], last[2], 0.1f); }
  void release() { add(PhaseKind::kRelease, last[0], last[1], last[2], 0.1f); }
  void add(PhaseKind k, float x, float y, float z, float speed) {
    IGE_ASSERT(s.num_phases < comp::kMaxWaypoints, "a skill plan fits kMaxWaypoints");
    int i = s.num_phases++;
    s.target[i][0] = x;
    s.target[i][1] = y;
    s.target[i][2] = z;
    s.target[i][3] = yaw;
    s.speed[i] = speed;
    s.kind[i] = static_cast<uint8_t>(k);
    s.relative[i] = rel;
    last[0] = x;
    last[1] = y;
    last[2] = z;
  }
};

// Nothing but table below (x, y): clear of the chest and its drawer pulled open, the cabinet and
// its door's sweep, the rack (perceived at `rack`), the belt and the button (the lab's map).
bool clear_table(float x, float y, const float rack[3]) {
  namespace L = layout;
  auto in = [&](float x0, float x1, float y0, float y1) {
    return x > x0 && x < x1 && y > y0 && y < y1;
  };
  const float dy = L::kDrawerOrigin[1] - 0.13f - L::kDrawerTravel - 0.1f;  // the pulled handle
  if (in(L::kDrawerOrigin[0] - 0.14f, L::kDrawerOrigin[0] + 0.14f, dy, L::kDrawerOrigin[1] + 0.15f))
    return false;
  if (in(L::kCabinetX[0] - 0.02f, L::kHinge[0] + 0.12f, L::kCabinetY[0] - 0.02f, -0.10f))
    return false;
  if (in(L::kBelt[0] - 0.03f, L::kBelt[1], L::kBelt[2] - 0.03f, L::kBelt[3] + 0.03f)) return false;
  if (in(L::kButton[0] - 0.05f, L::kButton[0] + 0.05f, L::kButton[1] - 0.05f,
         L::kButton[1] + 0.05f))
    return false;
  return !in(rack[0] - 0.08f, rack[0] + 0.08f, rack[1] - 0.08f, rack[1] + 0.08f);
}

}  // namespace

void plan_skill(int skill, const comp::Perception& per, const comp::HandState& hand,
                const SkillBodies& b, comp::SkillState& s, int carried) {
  namespace L = layout;
  const bool had_plan = s.skill >= 0 && s.num_phases > 0;
  const float prev_yaw = had_plan ? s.target[std::min(s.phase, s.num_phases - 1)][3] : 0.0f;
  // Where what the hand carries goes back to: where the interrupted plan was putting it back (it
  // was itself interrupted while carrying), else where it took hold of it (its grasp waypoint).
  const bool carrying = carried >= 0;
  float picked[2] = {hand.pos[0], hand.pos[1]};
  int back = -1;
  for (int i = 0; carrying && i < s.num_phases && back < 0; ++i)
    if (s.kind[i] == static_cast<uint8_t>(PhaseKind::kSetDown)) back = i;
  for (int i = 0; carrying && i < s.num_phases && back < 0; ++i)
    if (s.kind[i] == static_cast<uint8_t>(PhaseKind::kGrasp)) back = i;
  if (back >= 0) {
    picked[0] = s.target[back][0];
    picked[1] = s.target[back][1];
  }
  s.skill = skill;
  s.phase = 0;
  s.num_phases = 0;
  s.ticks_in_phase = 0;
  s.decisions = 0;
  s.grasp_object = -1;
  s.grasp_rigid = 0;
  s.gripper_closed = 0;
  s.held = 0;
  s.retries = 0;
  s.searches = 0;
  s.retry_phase = -1;
  s.tracked[0] = s.tracked[1] = -1;
  s.held_offset[0] = s.held_offset[1] = 0;
  for (int i = 0; i < comp::kMaxWaypoints; ++i) s.relative[i] = 0;
  Planner p{s};
  const float* P = nullptr;
  // From here on the plan works on perceived object `o`: its waypoints follow the estimate.
  auto track = [&](int o) {
    P = per.pos[o];
    s.tracked[0] = static_cast<int8_t>(o);
    for (int i = 0; i < 3; ++i) s.basis[0][i] = P[i];
    s.retry_phase = static_cast<int8_t>(s.num_phases);  // the approach, where a retry starts
    p.rel = 1;
  };
  // Lift clear first: an interrupted skill may have left the fingers round a handle or beside an
  // object, and sliding sideways would drag it along (close the drawer, swing the door).
  float cx = hand.pos[0], cy = hand.pos[1], hz = hand.pos[2];  // where the hand will be
  if (carrying) {
    // Over clear table: set down below the hand. Over the drawer, the cabinet, the rack, the
    // belt or the button: put back where it was picked up (the vial into the box's insert, the
    // cover onto the box; set down there they land on a wall's edge, tilted, or beside the box
    // where the fingers cannot reach round them). The rack, taken from under the cabinet's roof,
    // is set down below the hand (PickPlace takes a rack outside the cabinet from above). Down
    // until it rests on something, let go, back up.
    p.yaw = prev_yaw;
    s.held = 1;  // the fingers keep still round it until the release
    s.gripper_closed = 1;
    float at[2] = {hand.pos[0], hand.pos[1]};
    if (carried != b.rack && !clear_table(at[0], at[1], per.pos[kPRack])) {
      hz = std::max(hz, 0.23f);  // the carrying height of PickDrop and PickInsert
      p.move(hand.pos[0], hand.pos[1], hz, 0.3f);
      at[0] = picked[0];
      at[1] = picked[1];
      p.move(at[0], at[1], hz, 0.4f);
    }
    p.add(PhaseKind::kSetDown, at[0], at[1], 0.0f, 0.15f);
    p.release();
    p.move(at[0], at[1], hz, 0.3f);
    cx = at[0];
    cy = at[1];
  }
  if (had_plan && hz < 0.45f) {
    p.yaw = prev_yaw;
    hz = std::min(std::max(hz + 0.08f, 0.30f), 0.48f);  // fingertips well above the rack and vial
    p.move(cx, cy, hz, 0.3f);
  }
  // Transit: a hand beyond the plane of the open cabinet door (where RotateOpen leaves it) goes
  // round the door's free edge first, so no plan sweeps the hand through the door leaf.
  if (cx > L::kHinge[0] - 0.02f && cy < -0.08f && cy > L::kHinge[1]) {
    // Out along the open door's normal first: a handle between the fingers slides out of them.
    const float out = std::max(cx + 0.05f, L::kHinge[0] + 0.1f);
    p.yaw = 0;
    p.move(out, cy, hz, 0.3f);
    p.yaw = 1.5707963f;  // long side of the hand along x, clear of the door's free edge
    // Past the free edge (never beyond y = -0.115 once the door is 85 % open), then in at x = 0.40,
    // clear of a door left short of fully open.
    p.move(out, -0.02f, hz, 0.4f);
    p.move(0.40f, -0.02f, hz, 0.4f);
  }
  switch (skill) {
    case kPull: {  // grip the drawer handle from above, pull it out along -y, let go, lift
      track(kPDrawerHandle);
      p.yaw = 0;
      s.grasp_object = b.drawer;
      p.move(P[0], P[1], P[2] + 0.10f, 0.5f);
      p.move(P[0], P[1], P[2], 0.25f);
      p.grasp();
      // To the rail's open end (the lab's map) from wherever the handle is: a Pull started again
      // on a half-open drawer must not pull the full travel, past the stop (the hand slips off).
      const float open_y = L::kDrawerOrigin[1] + L::kDrawerHandleLocal[1] - L::kDrawerTravel;
      const float pull_y = std::max(P[1] - L::kDrawerTravel, open_y) - 0.005f;
      p.move(P[0], pull_y, P[2], 0.15f);
      p.release();
      p.move(P[0], pull_y + 0.005f, P[2] + 0.12f, 0.4f);
      break;
    }
    case kPickDrop: {  // lift the cover by its knob, put it down at the unpack location
      track(kPBoxCover);
      p.yaw = 0;
      s.grasp_object = b.cover;
      s.grasp_rigid = 1;
      // The knob's upper half: the fingertips stay clear of the plate (a stiff arm pressing a
      // tip onto the cover wedges it on the box).
      const float kz = P[2] + L::kKnobZ + 0.004f;
      p.move(P[0], P[1], kz + 0.10f, 0.5f);
      p.move(P[0], P[1], kz, 0.25f);
      p.grasp();
      p.rel = 0;  // carried: the cover moves with the hand
      // Up and away from the chest, whose top plate overhangs the cover's back edge.
      p.move(P[0], P[1] - 0.02f, kz + 0.12f, 0.3f);
      const float drop = L::kCoverThick + L::kKnobZ + 0.012f;
      p.move(L::kUnpack[0], L::kUnpack[1], kz + 0.12f, 0.5f);
      p.move(L::kUnpack[0], L::kUnpack[1], drop, 0.25f);
      p.release();
      p.move(L::kUnpack[0], L::kUnpack[1], drop + 0.15f, 0.4f);
      break;
    }
    case kRotateOpen: {  // grip the door handle, walk it round the hinge, let go, back off
      track(kPDoorHandle);
      s.grasp_object = b.door;
      const float z = P[2] + (L::kDoorHandleTop - L::kDoorHandleLocal[2]) - 0.02f;
      // The hinge is part of the (static) cabinet, known from the lab's map; the door's present
      // angle comes from where the handle is perceived.
      const float hx = L::kHinge[0], hy = L::kHinge[1];
      const float lx = L::kDoorHandleLocal[0], ly = L::kDoorHandleLocal[1];
      const float th0 =
          std::clamp(std::atan2(ly, lx) - std::atan2(P[1] - hy, P[0] - hx), 0.0f, L::kDoorOpen);
      const float th1 = 0.97f * L::kDoorOpen;
      // Open already (to within the estimate's error): nothing to turn. Reaching for the handle
      // from inside would sweep the hand through the door leaf.
      if (th0 >= th1 - 0.08f) {
        s.grasp_object = -1;
        p.rel = 0;
        if (s.num_phases == 0) p.move(hand.pos[0], hand.pos[1], hand.pos[2], 0.3f);  // stay
        break;
      }
      p.yaw = 1.5707963f - th0;
      p.move(P[0], P[1], z + 0.08f, 0.5f);
      p.move(P[0], P[1], z, 0.2f);
      p.grasp();
      p.rel = 0;  // the arc is about the hinge, from the lab's map
      const int arc = std::max(1, static_cast<int>(std::ceil((th1 - th0) / 0.27f)));
      for (int k = 1; k <= arc; ++k) {
        float th = th0 + (th1 - th0) * static_cast<float>(k) / static_cast<float>(arc);
        float c = std::cos(th), sn = std::sin(th);
        // The hand turns with the door (about the handle's axis, the grasp pivot), so its long
        // side never sweeps into the door leaf.
        p.yaw = 1.5707963f - th;
        p.move(hx + lx * c + ly * sn, hy - lx * sn + ly * c, z, 0.15f);
      }
      p.release();
      // Out along the open door's normal: the handle slides out between the fingers.
      p.move(p.last[0] + 0.05f * std::sin(th1), p.last[1] + 0.05f * std::cos(th1), z, 0.3f);
      break;
    }
    case kPickPlace: {  // reach into the cabinet for the rack's post, carry it to its location
      track(kPRack);
      p.yaw = 1.5707963f;
      s.grasp_object = b.rack;
      s.grasp_rigid = 1;
      const float px = P[0] + L::kRackPost[0], py = P[1] + L::kRackPost[1],
                  pz = P[2] + L::kRackPost[2];
      // In the cabinet (under its roof) the post is reached from the open front, 17 cm out;
      // a rack set down elsewhere (its skill interrupted) from straight above.
      const bool in_cabinet = P[1] < L::kCabinetY[1] + 0.05f;
      const float out = in_cabinet ? 0.17f : 0.0f;
      p.move(px, py + out, pz + 0.10f, 0.5f);
      if (in_cabinet) p.move(px, py + out, pz, 0.3f);
      p.move(px, py, pz, 0.15f);
      p.grasp();
      p.rel = 0;
      p.move(px, py, pz + 0.02f, 0.1f);
      if (in_cabinet) p.move(px, py + out, pz + 0.02f, 0.25f);
      const float gx = L::kRackLocation[0] + L::kRackPost[0],
                  gy = L::kRackLocation[1] + L::kRackPost[1];
      const float gz = 0.005f + L::kRackPost[2] + 0.004f;
      p.move(px, py + out, gz + 0.12f, 0.3f);
      p.move(gx, gy, gz + 0.12f, 0.5f);
      p.move(gx, gy, gz, 0.15f);
      p.release();
      p.move(gx, gy, gz + 0.12f, 0.3f);
      break;
    }
    case kPickInsert: {  // pick the vial out of the box, lower it into the rack's holder
      const float* R = per.pos[kPRack];
      track(kPVial);
      p.yaw = 1.5707963f;
      s.grasp_object = b.vial;
      s.grasp_rigid = 1;
      const float up = 0.23f;
      p.move(P[0], P[1], P[2] + 0.14f, 0.5f);
      p.move(P[0], P[1], P[2] + 0.02f, 0.2f);
      p.grasp();
      p.rel = 0;
      p.move(P[0], P[1], up, 0.3f);
      // Into the holder: these waypoints follow the rack's estimate.
      s.tracked[1] = kPRack;
      for (int i = 0; i < 3; ++i) s.basis[1][i] = R[i];
      p.rel = 2;
      const float hx = R[0] + L::kRackHole[0], hy = R[1] + L::kRackHole[1];
      p.move(hx, hy, up, 0.4f);
      p.move(hx, hy, R[2] + 0.005f + L::kVialHalf + 0.006f + 0.02f, 0.1f);
      p.release();
      p.move(hx, hy, up, 0.3f);
      break;
    }
    case kPush: {  // fingers open behind the rack's rail, push it onto the conveyor
      track(kPRack);
      p.yaw = 0;
      const float z = 0.035f;
      const float sx = P[0] + L::kRackRailX - 0.018f;
      p.move(sx, P[1], 0.15f, 0.5f);
      p.move(sx, P[1], z, 0.3f);
      p.rel = 0;
      p.move(L::kPushTarget[0] + L::kRackRailX - 0.007f, L::kPushTarget[1], z, 0.12f);
      p.move(L::kPushTarget[0] + L::kRackRailX - 0.03f, L::kPushTarget[1], 0.15f, 0.3f);
      break;
    }
    case kButton: {  // closed fingers press the cap past its travel, lift, go back home
      track(kPButton);
      p.yaw = 0;
      const float* at = s.num_phases > 0 ? p.last : hand.pos;  // no move: one tick
      p.add(PhaseKind::kClose, at[0], at[1], at[2], 0.1f);
      p.move(P[0], P[1], P[2] + 0.10f, 0.5f);
      p.move(P[0], P[1], P[2] + 0.005f - 0.02f, 0.1f);
      p.move(P[0], P[1], P[2] + 0.10f, 0.3f);
      p.rel = 0;
      p.move(hand.start[0], hand.start[1], hand.start[2], 0.4f);
      break;
    }
    default:
      IGE_ASSERT(false, "skill index checked by VecEnv::check_actions");
  }
  if (s.grasp_object < 0) s.retry_phase = -1;  // nothing to grasp, nothing to retry
}

namespace {
bool past_grasp(const comp::SkillState& s) {
  for (int i = 0; i < s.phase && i < s.num_phases; ++i)
    if (s.kind[i] == static_cast<uint8_t>(PhaseKind::kGrasp)) return true;
  return false;
}
}  // namespace

bool follow_estimate(const comp::Perception& per, const float tcp[3], comp::SkillState& s) {
  if (s.phase >= s.num_phases) return false;
  bool moved = false;
  // The object held rigidly sits where the grasp closed on it, not on the tool centre point: the
  // place's waypoints move against its perceived offset (filtered in the hand's frame while held).
  // Only once a few measurements in the hand outweigh the estimate from before the grasp.
  if (s.held && s.grasp_rigid && s.tracked[0] >= 0 && s.tracked[1] >= 0 &&
      per.in_hand == s.tracked[0] && per.samples[s.tracked[0]] >= 5) {
    const float* e = per.pos[s.tracked[0]];
    const float d[2] = {e[0] - tcp[0] - s.held_offset[0], e[1] - tcp[1] - s.held_offset[1]};
    if (d[0] * d[0] + d[1] * d[1] >= 1e-6f) {
      for (int i = s.phase; i < s.num_phases; ++i)
        if (s.relative[i] == 2)
          for (int a = 0; a < 2; ++a) s.target[i][a] -= d[a];
      for (int a = 0; a < 2; ++a) s.held_offset[a] += d[a];
      moved = true;
    }
  }
  for (int k = 0; k < 2; ++k) {
    if (s.tracked[k] < 0) continue;
    // The object to take hold of stops steering the plan once the grasp closed on it, also
    // after the release (a pulled drawer's handle has moved with the hand; the lift that
    // follows must not chase it). A retry goes back before the grasp and follows it again.
    if (k == 0 && (s.held || past_grasp(s))) continue;
    const float* e = per.pos[s.tracked[k]];
    const float d[3] = {e[0] - s.basis[k][0], e[1] - s.basis[k][1], e[2] - s.basis[k][2]};
    // Below a millimetre the plan stands (a settled mean moves by less).
    if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < 1e-6f) continue;
    const uint8_t tag = static_cast<uint8_t>(k + 1);
    bool ahead = false;
    for (int i = s.phase; i < s.num_phases; ++i)
      if (s.relative[i] == tag) {
        ahead = true;
        for (int a = 0; a < 3; ++a) s.target[i][a] += d[a];
      }
    if (!ahead) continue;
    for (int a = 0; a < 3; ++a) s.basis[k][a] = e[a];
    moved = true;
  }
  return moved;
}

}  // namespace ige::roman
