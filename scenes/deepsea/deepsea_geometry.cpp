// DeepSea as shapes, for `ige render` and anything else that draws a scene from its geometry.
//
// World frame: the grid lies in the plane z = 0 with cell (row, col) covering x in [col, col + 1]
// and y in [N - 1 - row, N - row], so row 0 is at the top of a top-down view with +y up, and a
// camera framing [0, N] x [0, N] maps cell (row, col) to the pixel columns col * W / N to
// (col + 1) * W / N and rows row * H / N to (row + 1) * H / N of a W x H frame.
//
// Shapes are flat boxes, the agent on top. The grid is static, so its boxes are made once: each
// row is cut into runs of cells of one kind, and consecutive rows cut the same way share one box
// per run (on first use: an env that is never drawn never pays for it). DeepSea's grid is then
// three boxes (the open rows, the traps, the goal) at any N,
// instead of N^2 cells (16 million at N = 4096): llvmpipe sets up every triangle on the CPU, so
// the box count is what the frame time grows with (384 boxes took 6 ms at 640 x 480, 4 take 1.5).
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
  s.kind = ShapeKind::kBox;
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
    std::call_once(grid_once_, [this] { make_grid(); });
    const int n = env_.config().size;
    const float fn = static_cast<float>(n);
    out.assign(grid_.begin(), grid_.end());
    // Where the last step left the agent: the terminal cell of a finished episode (before the
    // automatic reset), so an episode's last frame shows how it ended. bsuite's row N (after its
    // last step) is drawn on the bottom row.
    comp::GridPosition p = env_.position_after_step(env);
    const int row = std::min(p.row, n - 1);
    const float half = n >= kBigAgentSize ? 2.0f : 0.5f;
    const float cx = static_cast<float>(p.col) + 0.5f, cy = fn - static_cast<float>(row) - 0.5f;
    ShapeInstance agent = flat_box(cx - half, cy - half, cx + half, cy + half, 0.05f,
                                   ShapeInstance::Category::kActor, kAgent, kAgentRgb);
    agent.dynamic = true;
    out.push_back(agent);
  }

  std::vector<std::string> object_names() const override {
    return {"cells", "traps", "goal", "agent"};
  }

 private:
  // The static boxes: each row cut into runs of one kind, consecutive rows cut alike sharing one.
  void make_grid() const {
    using comp::CellKind;
    const int n = env_.config().size;
    const float fn = static_cast<float>(n);
    struct Run {
      int c0, c1;
      CellKind kind;
      bool operator==(const Run&) const = default;
    };
    auto row_runs = [&](int r) {
      std::vector<Run> runs;
      for (int c = 0; c < n; ++c) {
        CellKind k = env_.cell(r, c).kind;
        if (runs.empty() || runs.back().kind != k)
          runs.push_back(Run{c, c + 1, k});
        else
          runs.back().c1 = c + 1;
      }
      return runs;
    };
    for (int r0 = 0; r0 < n;) {
      std::vector<Run> runs = row_runs(r0);
      int r1 = r0 + 1;
      while (r1 < n && row_runs(r1) == runs) ++r1;
      // Rows r0 .. r1 - 1 span y in [N - r1, N - r0].
      for (const Run& run : runs) {
        const float* rgb = run.kind == CellKind::kGoal   ? kGoalRgb
                           : run.kind == CellKind::kTrap ? kTrapRgb
                                                         : kOpenRgb;
        ShapeInstance::Category cat = run.kind == CellKind::kGoal ? ShapeInstance::Category::kGoal
                                      : run.kind == CellKind::kTrap
                                          ? ShapeInstance::Category::kHazard
                                          : ShapeInstance::Category::kGridCell;
        uint16_t obj = run.kind == CellKind::kGoal   ? kGoal
                       : run.kind == CellKind::kTrap ? kTraps
                                                     : kCells;
        grid_.push_back(flat_box(static_cast<float>(run.c0), fn - static_cast<float>(r1),
                                 static_cast<float>(run.c1), fn - static_cast<float>(r0), 0.0f, cat,
                                 obj, rgb));
      }
      r0 = r1;
    }
  }

  const DeepSeaEnv& env_;
  mutable std::once_flag grid_once_;
  mutable std::vector<ShapeInstance> grid_;  // the static boxes, made on first use
};

}  // namespace

std::unique_ptr<SceneGeometry> make_geometry(const DeepSeaEnv& env) {
  return std::make_unique<DeepSeaGeometry>(env);
}

}  // namespace ige::deepsea
