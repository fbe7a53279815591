// The physics library's one translation unit: its concerns are one file each (world_impl.hpp
// says which), compiled together so that the compiler inlines and contracts floating-point
// expressions across them as it did when they were one file. Compiled apart, ROMAN's trajectories
// differed in the last bits (a door handle's position in the 8th digit after 13 decisions),
// which would be a new scene revision.
#include "systems/physics/contacts.cpp"
#include "systems/physics/grasp.cpp"
#include "systems/physics/kinematic.cpp"
#include "systems/physics/step.cpp"
#include "systems/physics/world.cpp"
