// DeepSea as shapes, for `ige render` and anything else that draws a scene from its geometry.
//
// World frame: the grid lies in the plane z = 0 with cell (row, col) covering x in [col, col + 1]
// and y in [N - 1 - row, N - row], so row 0 is at the top of a top-down view with +y up, and a
// camera framing [0, N] x [0, N] maps cell (row, col) to the pixel columns col * W / N to
// (col + 1) * W / N and rows row * H / N to (row + 1) * H / N of a W x H frame.
//
// Shapes are flat boxes stacked in z so a top-down view shows the right one: the open rows (one
// box per row: a box per cell would be N^2 shapes per frame, 16 million at N = 4096, for the same
// picture), then the traps and the goal, then the agent on top.
#include <mutex>

#include "scenes/deepsea/deepsea.hpp"

namespace ige::deepsea {
namespace {

// The paper's picture: blue agent, green goal, red traps, light open cells.
constexpr float kOpenRgb[3] = {0.90f, 0.91f, 0.93f};
constexpr float kTrapRgb[3] = {0.85f, 0.13f, 0.13f};
constexpr float kGoalRgb[3] = {0.13f, 0.70f, 0.22f};
constexpr float kAgentRgb[3] = {0.10f, 0.30f, 0.95f};
// From this size on a one-cell agent is a few pixels at most, so it is drawn four cells wide,
// as in the paper's figure.
constexpr int kBigAgentSize = 128;

enum Object : uint16_t { kCells = 0, kTraps = 1, kGoal = 2, kAgent = 3 };

ShapeInstance flat_box(float x0, float y0, float x1, float y1, float z, ShapeInstance::Category cat,
                       uint16_t object, const float rgb[3]) {
  ShapeInstance s;
  s.kind = ShapeInstance::Kind::kBox;
  s.category = cat;
  s.object = object;
  s.size[0] = 0.5f * (x1 - x0);
  s.size[1] = 0.5f * (y1 - y0);
  s.size[2] = 0.01f;
  s.pos[0] = 0.5f * (x0 + x1);
  s.pos[1] = 0.5f * (y0 + y1);
  s.pos[2] = z;
  for (int k = 0; k < 3; ++k) s.rgb[k] = rgb[k];
  return s;
}

class DeepSeaGeometry final : public SceneGeometry {
 public:
  explicit DeepSeaGeometry(const DeepSeaEnv& env) : env_(env) {}

  void shapes(int env, std::vector<ShapeInstance>& out) const override {
    using Cat = ShapeInstance::Category;
    const int n = env_.config().size;
    const float fn = static_cast<float>(n);
    out.clear();
    out.reserve(static_cast<size_t>(2 * n + 2));
    for (int r = 0; r < n - 1; ++r) {
      float y0 = fn - 1.0f - static_cast<float>(r);
      out.push_back(flat_box(0.0f, y0, fn, y0 + 1.0f, 0.0f, Cat::kCell, kCells, kOpenRgb));
    }
    for (int c = 0; c < n; ++c) {
      const bool goal = env_.cell(n - 1, c).kind == comp::CellKind::kGoal;
      float x0 = static_cast<float>(c);
      out.push_back(flat_box(x0, 0.0f, x0 + 1.0f, 1.0f, 0.0f, goal ? Cat::kGoal : Cat::kTrap,
                             goal ? kGoal : kTraps, goal ? kGoalRgb : kTrapRgb));
    }
    // Where the last step left the agent: the terminal cell of a finished episode (before the
    // automatic reset), so an episode's last frame shows how it ended. bsuite's row N (after its
    // last step) is drawn on the bottom row.
    comp::GridPosition p = env_.position_after_step(env);
    const int row = std::min(p.row, n - 1);
    const float half = n >= kBigAgentSize ? 2.0f : 0.5f;
    const float cx = static_cast<float>(p.col) + 0.5f, cy = fn - static_cast<float>(row) - 0.5f;
    ShapeInstance agent =
        flat_box(cx - half, cy - half, cx + half, cy + half, 0.05f, Cat::kAgent, kAgent, kAgentRgb);
    agent.dynamic = true;
    out.push_back(agent);
  }

  std::vector<std::string> object_names() const override {
    return {"cells", "traps", "goal", "agent"};
  }

 private:
  const DeepSeaEnv& env_;
};

}  // namespace

const SceneGeometry* DeepSeaEnv::geometry() const {
  std::call_once(geometry_once_, [this] { geometry_ = std::make_unique<DeepSeaGeometry>(*this); });
  return geometry_.get();
}

}  // namespace ige::deepsea
