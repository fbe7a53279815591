#pragma once
/// The lab's systems (systems.cpp): free functions over the components they name, registered with
/// that list (engine/env_system.hpp), in the order roman_env.hpp shows.
#include "engine/schedule.hpp"
#include "engine/world.hpp"
#include "scenes/roman/roman_env.hpp"

namespace ige::roman {

/// Adds act, the decision's substep loop and evaluate, observe to `schedule`.
void add_lab_systems(RomanEnv::Ctx& ctx, World& world, Schedule& schedule);

/// The gating observation of env `env` (the observe system; reset_env runs it too).
void observe(RomanEnv::Ctx& ctx, int env, const comp::HandState& hand, const comp::Perception& per,
             const comp::ObjectsOfInterest& oi, comp::GatingNoise& noise);

}  // namespace ige::roman
