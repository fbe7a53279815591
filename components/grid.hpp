#pragma once
/// Grid-world components (DeepSea).
#include <cstdint>

namespace ige::comp {

/// An agent's cell. row: 0 (top) .. N-1 (bottom), or N after bsuite's last step; col: 0 .. N-1.
struct GridPosition {
  int32_t row = 0;
  int32_t col = 0;
};
static_assert(sizeof(GridPosition) == 8);

/// What kind of cell a grid cell is, for rewards and pictures.
enum class CellKind : uint8_t { kOpen = 0, kTrap = 1, kGoal = 2 };

/// A grid cell, shared by every env instance (stored once).
/// right_action: the action index (0 or 1) that means "right" in this cell (bsuite's mapping).
struct GridCell {
  uint8_t right_action = 1;
  CellKind kind = CellKind::kOpen;
};
static_assert(sizeof(GridCell) == 2);

/// bsuite's "bad episode" flag: the agent left the optimal (diagonal) path with a left move.
struct BadEpisode {
  uint8_t value = 0;
};
static_assert(sizeof(BadEpisode) == 1);

/// Index of the one-hot observation element currently set (bsuite), -1 when none; lets the
/// observation system clear one element instead of rewriting N x N floats every step.
struct OneHotIndex {
  int32_t index = -1;
};
static_assert(sizeof(OneHotIndex) == 4);

/// How far the agent has kept to the optimal (diagonal) path this episode, the partial progress
/// (DeepSeaEnv::progress): paper variant, the diagonal cells reached (the start counts); bsuite,
/// the right moves made from a diagonal cell that kept the agent on it (the last row's paid move
/// counts). Either way N when the whole path was followed.
struct PathRows {
  int32_t rows = 0;
};
static_assert(sizeof(PathRows) == 4);

}  // namespace ige::comp
