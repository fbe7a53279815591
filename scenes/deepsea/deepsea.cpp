#include "scenes/deepsea/deepsea.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <utility>

#include "engine/error.hpp"
#include "scenes/scene_flags.hpp"

namespace ige::deepsea {

using comp::BadEpisode;
using comp::CellKind;
using comp::GridCell;
using comp::GridPosition;
using comp::OneHotIndex;
using comp::PathRows;

const char* variant_name(Variant v) {
  return v == Variant::kBsuite ? "bsuite" : "paper";
}

namespace {

// Every DeepSea flag, once: its name, help, type, range, and the Config member it sets (whose
// initialiser is the default help shows).
const SceneFlagTable<Config>& table() {
  static const SceneFlagTable<Config> t = [] {
    SceneFlagTable<Config> f;
    f.one_of("variant", "bsuite or paper", "a variant", &Config::variant,
             std::vector<std::pair<std::string, Variant>>{
                 {variant_name(Variant::kBsuite), Variant::kBsuite},
                 {variant_name(Variant::kPaper), Variant::kPaper}});
    f.integer("size", "grid size N, 1 to " + std::to_string(kMaxSize), &Config::size, 1, kMaxSize);
    f.boolean("randomize-actions", "bsuite: per-cell random action mapping, true|false",
              &Config::randomize_actions);
    f.integer("mapping-seed", "bsuite: seed of the action mapping", &Config::mapping_seed, 0,
              4294967295LL);
    f.boolean("stochastic", "bsuite: the windy version, true|false", &Config::stochastic);
    f.integer("max-steps", "time limit in steps that sets truncated", &Config::max_episode_steps, 0,
              1 << 30, "none");
    return f;
  }();
  return t;
}

}  // namespace

Config parse_config(const SceneArgs& args) {
  const Config c = table().parse(args);
  // The rows whose help starts "bsuite:" belong to that variant.
  std::vector<std::string> bsuite_only;
  bool given = false;
  for (const auto& row : table().rows())
    if (row.flag.help.rfind("bsuite:", 0) == 0) {
      bsuite_only.push_back("--" + row.flag.name);
      given = given || args.count(row.flag.name) > 0;
    }
  if (c.variant == Variant::kPaper && given) {
    std::string names;
    for (size_t k = 0; k < bsuite_only.size(); ++k)
      names += (k == 0 ? "" : k + 1 == bsuite_only.size() ? " and " : ", ") + bsuite_only[k];
    throw UsageError(names + " belong to --variant bsuite");
  }
  return c;
}

namespace {
llm::RuleAnswer rate_state(const std::string& state, const std::vector<std::string>& actions);
}  // namespace

const SceneInfo& scene_info() {
  static const SceneInfo info = [] {
    SceneInfo i;
    i.name = "deepsea";
    i.summary = "the N x N DeepSea grid (the paper's variant or bsuite's)";
    i.flags = table().flags();
    // No PPO setting of its own: the trainer's generic one (trainers/config.hpp: 16-step
    // rollouts, GAE lambda 0.95, entropy 0.01) is DeepSea's for every method, so the methods are
    // compared on one setting (scripts/tune_deepsea.py scores candidate settings over all methods).
    // The one default it sets is staggered starts (one episode of random steps, each env
    // restarting at a random one): every DeepSea episode lasts exactly its longest, so envs
    // started together would stay in lock-step and every 16-step rollout would hold one band of
    // rows only, the top rows trained once per episode's worth of updates.
    i.train_defaults = {{"ppo", {{"stagger_steps", -1}}}};
    i.make = [](const SceneArgs& args, int num_envs, Executor& exec) -> std::unique_ptr<VecEnv> {
      return std::make_unique<DeepSeaEnv>(parse_config(args), num_envs, exec);
    };
    // The paper: 5 seeds for sizes 8 and 64, 3 for 128 and 192.
    i.paper_seeds = [](const SceneArgs& args) { return parse_config(args).size > 64 ? 3 : 5; };
    // Optimal play: always the action that moves right (down-right in the paper's variant; in
    // bsuite's, whichever action the cell maps to "right").
    i.oracle = [](const VecEnv& env, int e) -> int32_t {
      const auto* ds = dynamic_cast<const DeepSeaEnv*>(&env);
      IGE_ASSERT(ds != nullptr, "deepsea's oracle takes a DeepSea env");
      return ds->right_action(e);
    };
    // The cell the step ended in, and bsuite's bad-episode flag.
    i.step_fields = [](const VecEnv& env, int e) {
      const auto& ds = scene_env<DeepSeaEnv>(env, "deepsea");
      nlohmann::json row = nlohmann::json::object();
      const GridPosition p = ds.position_after_step(e);
      row["row"] = p.row;
      row["col"] = p.col;
      if (ds.config().variant == Variant::kBsuite)
        row["bad_episode"] = ds.bad_episode_after_step(e);
      return row;
    };
    i.rules = [](const SceneArgs&) -> llm::TaskRules { return rate_state; };
    return i;
  }();
  return info;
}

namespace {
// The offline rater's rules (SceneInfo::rules), read from this scene's own state_text: the goal
// is reachable only while the columns left to go do not exceed the rows left.
llm::RuleAnswer rate_state(const std::string& state, const std::vector<std::string>& actions) {
  llm::RuleAnswer a;
  int x = 0, y = 0, gx = 0, gy = 0;
  const size_t at = state.find("Agent position:");
  if (at == std::string::npos ||
      std::sscanf(state.c_str() + at, "Agent position: x=%d, y=%d. Goal position: x=%d, y=%d", &x,
                  &y, &gx, &gy) != 4) {
    a.error = "not a DeepSea state (no agent and goal position)";
    return a;
  }
  const int cols = gx - x, rows = gy - y;
  float right = 0, stay = 0;
  // bsuite's actions are "left" / "right": there "left" leaves the goal column, and only a right
  // move in it at the bottom is paid.
  const bool bsuite = std::find(actions.begin(), actions.end(), "right") != actions.end();
  if (cols <= 0 && bsuite) {
    right = 1, stay = 0;
    a.reasoning = "The agent is in the goal column; only moving right there is paid.";
  } else if (cols <= 0) {
    right = stay = 1;  // in the goal column: both actions keep it (down-right clamps)
    a.reasoning = "The agent is already in the goal column, so either move keeps it there.";
  } else if (cols == rows) {
    right = 1, stay = 0;
    a.reasoning = "The agent needs a right move on every remaining row to reach the goal.";
  } else if (cols < rows) {
    right = 1, stay = 0.5f;
    a.reasoning = "The agent has spare rows; moving right still brings it closer to the goal.";
  } else {
    right = stay = 0;
    a.reasoning = "The goal can no longer be reached from here.";
  }
  for (const auto& name : actions) {
    const int j = static_cast<int>(a.ratings.size());
    if (name == "down-right" || name == "right") {
      a.ratings.push_back(right);
      if (cols > rows) a.plausible_wrong.push_back(j);  // off the path: "I can still make it"
    } else if (name == "down" || name == "left") {
      a.ratings.push_back(stay);
      if (cols > 0 && cols <= rows) a.plausible_wrong.push_back(j);  // on it: "down is safe"
    } else {
      a.error = "unknown DeepSea action '" + name + "'";
    }
  }
  // The systematic model's features: the cell, its rank among the cells an episode can be rated
  // in (col <= row, row by row: a band of positions is a band of rows), and the move misread
  // there (the plausible wrong one; none in the goal column).
  const int n = gx + 1, rated_rows = bsuite ? n : std::max(1, n - 1);
  const int r = std::clamp(y, 0, rated_rows - 1), c = std::clamp(x, 0, r);
  const double total = 0.5 * rated_rows * (rated_rows + 1);
  a.key = "deepsea x=" + std::to_string(x) + " y=" + std::to_string(y);
  a.position = (0.5 * r * (r + 1) + c + 0.5) / total;
  a.misread = a.plausible_wrong.empty() ? -1 : a.plausible_wrong.front();
  a.feature_name = "row";
  a.feature_value = y;
  return a;
}
}  // namespace

// numpy's legacy RandomState(seed) is MT19937 seeded by init_genrand (the same recurrence as
// std::mt19937's seed), its doubles take 53 bits from two outputs, and binomial(1, p) with
// n * p <= 30 is the inversion algorithm, which for n = 1 returns (U > (1 - p)^n). Reproducing it
// gives bsuite's own mapping for a given mapping_seed.
std::vector<uint8_t> bsuite_action_mapping(int size, uint32_t mapping_seed) {
  std::mt19937 mt(mapping_seed);
  const double qn = std::exp(1.0 * std::log(1.0 - 0.5));
  std::vector<uint8_t> m(static_cast<size_t>(size) * static_cast<size_t>(size));
  for (auto& x : m) {
    uint32_t a = mt() >> 5, b = mt() >> 6;
    double u = (a * 67108864.0 + b) / 9007199254740992.0;
    x = u > qn ? 1 : 0;
  }
  return m;
}

DeepSeaEnv::DeepSeaEnv(const Config& config, int num_envs, Executor& exec)
    : BatchEnv(num_envs, exec, config.max_episode_steps), cfg_(config) {
  const int n = cfg_.size;
  IGE_ASSERT(n >= 1 && n <= kMaxSize, "size checked by parse_config");

  // Shared entities: the grid cells, stored once for every env instance.
  cells_ = world().create_shared_table<GridCell>("cells", n * n);
  auto cells = world().column<GridCell>(cells_);
  std::vector<uint8_t> mapping;
  if (cfg_.variant == Variant::kBsuite && cfg_.randomize_actions)
    mapping = bsuite_action_mapping(n, cfg_.mapping_seed);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) {
      GridCell& cell = cells[static_cast<size_t>(r * n + c)];
      cell.right_action = mapping.empty() ? 1 : mapping[static_cast<size_t>(r * n + c)];
      cell.kind = r < n - 1 ? CellKind::kOpen : (c == n - 1 ? CellKind::kGoal : CellKind::kTrap);
    }

  // Per-env entities: one agent per env instance, all in one table.
  agents_ = world().create_table<GridPosition, BadEpisode, OneHotIndex, PathRows>("agents", 1);

  TaskInfo task;
  if (cfg_.variant == Variant::kBsuite) {
    // bsuite: the optimal policy collects 1 (times the chance that all N - 1 right moves succeed
    // in the stochastic version) minus the move cost; the worst deterministic return pays N - 1
    // right moves without reaching the treasure.
    double no_cost = cfg_.stochastic ? std::pow(1.0 - 1.0 / n, n - 1) : 1.0;
    task.optimal_return = no_cost - cfg_.unscaled_move_cost;
    task.worst_return = -cfg_.unscaled_move_cost * (n - 1) / n;
  } else {
    task.optimal_return = 1.0;
    task.worst_return = n == 1 ? 1.0 : -1.0;
  }
  last_pos_.resize(static_cast<size_t>(num_envs));
  last_bad_.resize(static_cast<size_t>(num_envs));
  last_path_.resize(static_cast<size_t>(num_envs));
  add_systems();

  std::vector<std::string> names = cfg_.variant == Variant::kBsuite
                                       ? std::vector<std::string>{"left", "right"}
                                       : std::vector<std::string>{"down", "down-right"};
  std::vector<std::string> action_labels =
      cfg_.variant == Variant::kBsuite && cfg_.randomize_actions
          ? std::vector<std::string>{"0", "1"}
          : names;
  Space obs = cfg_.variant == Variant::kBsuite
                  ? Space::box({n, n}, 0.0f, 1.0f)
                  : Space::box({4}, 0.0f, 1.0f, {"agent_x", "agent_y", "goal_x", "goal_y"});
  task.scene = "deepsea";
  task.variant = variant_name(cfg_.variant);
  task.action_names = names;
  task.max_episode_steps = cfg_.variant == Variant::kBsuite ? n : std::max(1, n - 1);
  if (cfg_.variant == Variant::kPaper)
    task.goal = "DeepSea is a " + std::to_string(n) + " x " + std::to_string(n) +
                " grid. The agent starts in the top-left cell (x=0, y=0) and every action moves it "
                "one row down: 'down' keeps its column, 'down-right' also moves it one column to "
                "the right (it cannot go past the right edge). The episode ends when the agent "
                "enters the bottom row. The goal is the bottom-right cell (x=" +
                std::to_string(n - 1) + ", y=" + std::to_string(n - 1) +
                "): reaching it gives +1; any other bottom cell gives -1.";
  else
    task.goal = "DeepSea (bsuite) is a " + std::to_string(n) + " x " + std::to_string(n) +
                " grid. The agent starts in the top-left cell and falls one row per step while "
                "moving left or right. Moving right costs " +
                std::to_string(cfg_.unscaled_move_cost / n) +
                "; moving right in the last column at the bottom gives +1. Reach the bottom-right "
                "cell.";
  finalize(std::move(obs), Space::discrete(2, action_labels), std::move(task));
  geometry_ = make_geometry(*this);
  offer<StateKeys>(this);
  offer<StateTexts>(this);
  offer<SceneGeometry>(geometry_.get());
  if (cfg_.variant == Variant::kBsuite) offer<OneHotObservations>(this);
  // bsuite's per-cell mapping makes index 1 "right" in some cells only.
  if (cfg_.variant == Variant::kBsuite && cfg_.randomize_actions) offer<NamedActions>(this);
}

// The systems of one step, in the order their effects must appear. Each is a free-standing loop
// over the env range it is given; reads and writes are declared so the schedule can order them
// (move -> {reward_done, observe} side by side -> the engine's time_limit -> auto_reset). The
// declarations are checked while a system runs: what it only reads it takes through the const
// World::column (std::as_const(world())), what it writes through the mutable one.
void DeepSeaEnv::add_systems() {
  const int n = cfg_.size;
  auto add = [this](SystemDesc s) {
    s.grain = cfg_.grain;
    schedule().add(std::move(s));
  };
  if (cfg_.variant == Variant::kPaper) {
    // move: 0 = down, 1 = down-right; both move one row down, down-right clamps at the edge.
    add(SystemDesc{
        .name = "move",
        .reads = ids<Action>(),
        .writes = ids<GridPosition, PathRows>(),
        .fn =
            [this, n](int b, int e) {
              GridPosition* __restrict pos = world().column<GridPosition>(agents_).data();
              PathRows* __restrict path = world().column<PathRows>(agents_).data();
              const Action* __restrict act = actions().data();
              for (int i = b; i < e; ++i) {
                pos[i].row = std::min(pos[i].row + 1, n - 1);
                pos[i].col = std::min(pos[i].col + act[i].value, n - 1);
                // Off the diagonal is for good (col <= row), so the last diagonal row counts.
                if (pos[i].row == pos[i].col) path[i].rows = pos[i].row + 1;
              }
            },
    });
    // reward_done: entering the bottom row ends the episode; the bottom cell's kind says +1 / -1.
    add(SystemDesc{
        .name = "reward_done",
        .reads = ids<GridPosition, GridCell>(),
        .writes = ids<RewardBuffer, DoneBuffer>(),
        .fn =
            [this, n](int b, int e) {
              // __restrict: the uint8 flags could alias anything, which would stop vectorisation.
              const World& w = std::as_const(world());
              const GridPosition* __restrict pos = w.column<GridPosition>(agents_).data();
              const GridCell* __restrict bottom = w.column<GridCell>(cells_).data() + (n - 1) * n;
              float* __restrict rew = reward_buffer().data();
              uint8_t* __restrict term = terminated_buffer().data();
              for (int i = b; i < e; ++i) {
                bool done = pos[i].row == n - 1;
                float r = bottom[pos[i].col].kind == CellKind::kGoal ? 1.0f : -1.0f;
                rew[i] = done ? r : 0.0f;
                term[i] = static_cast<uint8_t>(done);
              }
            },
    });
    // observe: write the agent's normalised x, y in place (the goal's half never changes).
    const float inv = n > 1 ? 1.0f / static_cast<float>(n - 1) : 0.0f;
    add(SystemDesc{
        .name = "observe",
        .reads = ids<GridPosition>(),
        .writes = ids<ObservationBuffer>(),
        .fn =
            [this, inv](int b, int e) {
              const GridPosition* __restrict pos =
                  std::as_const(world()).column<GridPosition>(agents_).data();
              float* __restrict obs = obs_buffer().data();
              for (int i = b; i < e; ++i) {
                obs[4 * i + 0] = static_cast<float>(pos[i].col) * inv;
                obs[4 * i + 1] = static_cast<float>(pos[i].row) * inv;
              }
            },
    });
    return;
  }

  // bsuite. move: remap the action through the cell, pay for right moves, find the treasure.
  const bool stochastic = cfg_.stochastic;
  const float move_cost = static_cast<float>(cfg_.unscaled_move_cost / n);
  add(SystemDesc{
      .name = "move",
      .reads = ids<Action, GridCell>(),
      .writes = ids<GridPosition, BadEpisode, PathRows, RewardBuffer, Pcg32>(),
      .fn =
          [this, n, stochastic, move_cost](int b, int e) {
            GridPosition* pos = world().column<GridPosition>(agents_).data();
            BadEpisode* bad = world().column<BadEpisode>(agents_).data();
            PathRows* path = world().column<PathRows>(agents_).data();
            const GridCell* cells = std::as_const(world()).column<GridCell>(cells_).data();
            const Action* act = actions().data();
            float* rew = reward_buffer().data();
            Pcg32* rng = rngs().data();
            for (int i = b; i < e; ++i) {
              GridPosition p = pos[i];
              bool right = act[i].value == cells[p.row * n + p.col].right_action;
              float r = (p.col == n - 1 && right) ? 1.0f : 0.0f;
              if (stochastic && p.row == n - 1 && (p.col == 0 || p.col == n - 1))
                r += static_cast<float>(rng[i].normal());
              if (right) {
                const bool on_path = p.row == p.col;
                // The windy version: a right move fails with probability 1 / N.
                if (!stochastic || rng[i].uniform_double() > 1.0 / n)
                  p.col = std::min(p.col + 1, n - 1);
                r -= move_cost;
                // Kept on the path: to the next diagonal cell, or the last row's paid move.
                if (on_path && (p.col == p.row + 1 || p.row == n - 1)) path[i].rows = p.row + 1;
              } else {
                if (p.row == p.col) bad[i].value = 1;  // it was on the optimal path and left it
                p.col = std::max(p.col - 1, 0);
              }
              p.row += 1;
              pos[i] = p;
              rew[i] = r;
            }
          },
  });
  add(SystemDesc{
      .name = "done",
      .reads = ids<GridPosition>(),
      .writes = ids<DoneBuffer>(),
      .fn =
          [this, n](int b, int e) {
            const GridPosition* pos = std::as_const(world()).column<GridPosition>(agents_).data();
            uint8_t* term = terminated_buffer().data();
            for (int i = b; i < e; ++i) term[i] = static_cast<uint8_t>(pos[i].row == n);
          },
  });
  // observe: move the single 1 of the one-hot grid (all zeros once the agent has left the grid).
  add(SystemDesc{
      .name = "observe",
      .reads = ids<GridPosition>(),
      .writes = ids<ObservationBuffer, OneHotIndex>(),
      .fn =
          [this, n](int b, int e) {
            const GridPosition* pos = std::as_const(world()).column<GridPosition>(agents_).data();
            OneHotIndex* hot = world().column<OneHotIndex>(agents_).data();
            float* obs = obs_buffer().data();
            const size_t nn = static_cast<size_t>(n) * static_cast<size_t>(n);
            for (int i = b; i < e; ++i) {
              float* row = obs + nn * static_cast<size_t>(i);
              if (hot[i].index >= 0) row[hot[i].index] = 0.0f;
              hot[i].index = pos[i].row < n ? pos[i].row * n + pos[i].col : -1;
              if (hot[i].index >= 0) row[hot[i].index] = 1.0f;
            }
          },
  });
}

void DeepSeaEnv::reset_env(int env, Pcg32& /*rng*/) {
  const int n = cfg_.size;
  size_t u = static_cast<size_t>(env);
  GridPosition& pos = world().column<GridPosition>(agents_)[u];
  BadEpisode& bad = world().column<BadEpisode>(agents_)[u];
  last_pos_[u] = pos;  // where the finished episode ended (read by position_after_step)
  last_bad_[u] = bad.value;
  PathRows& path = world().column<PathRows>(agents_)[u];
  last_path_[u] = path.rows;
  pos = GridPosition{0, 0};
  bad.value = 0;
  path.rows = cfg_.variant == Variant::kPaper ? 1 : 0;  // the paper's start cell is on the path
  auto obs = obs_row(env);
  if (cfg_.variant == Variant::kPaper) {
    obs[0] = 0.0f;
    obs[1] = 0.0f;
    obs[2] = n > 1 ? 1.0f : 0.0f;
    obs[3] = n > 1 ? 1.0f : 0.0f;
  } else {
    OneHotIndex& hot = world().column<OneHotIndex>(agents_)[u];
    if (hot.index >= 0) obs[static_cast<size_t>(hot.index)] = 0.0f;
    hot.index = 0;
    obs[0] = 1.0f;
  }
}

std::span<const GridPosition> DeepSeaEnv::positions() const {
  return world().column<GridPosition>(agents_);
}

void DeepSeaEnv::save_scene_state(ByteWriter& w) const {
  w.put_vec(last_pos_);
  w.put_vec(last_bad_);
  w.put_vec(last_path_);
}

void DeepSeaEnv::load_scene_state(ByteReader& r) {
  r.get_into(std::span<comp::GridPosition>(last_pos_), "DeepSea's last positions");
  r.get_into(std::span<uint8_t>(last_bad_), "DeepSea's bad-episode flags");
  r.get_into(std::span<int32_t>(last_path_), "DeepSea's path rows");
}

comp::GridPosition DeepSeaEnv::position_after_step(int env) const {
  size_t u = static_cast<size_t>(env);
  return (terminated()[u] | truncated()[u]) ? last_pos_[u] : positions()[u];
}

bool DeepSeaEnv::bad_episode_after_step(int env) const {
  size_t u = static_cast<size_t>(env);
  if (terminated()[u] | truncated()[u]) return last_bad_[u] != 0;
  return world().column<BadEpisode>(agents_)[u].value != 0;
}

const GridCell& DeepSeaEnv::cell(int row, int col) const {
  return world().column<GridCell>(cells_)[static_cast<size_t>(row * cfg_.size + col)];
}

bool DeepSeaEnv::is_success(int, double ret) const {
  return ret > 0.5;
}

double DeepSeaEnv::progress(int env) const {
  const size_t u = static_cast<size_t>(env);
  const int32_t rows = (terminated()[u] | truncated()[u])
                           ? last_path_[u]
                           : world().column<PathRows>(agents_)[u].rows;
  return static_cast<double>(rows) / cfg_.size;
}

void DeepSeaEnv::state_keys(std::span<uint64_t> out) const {
  auto pos = positions();
  const uint64_t n = static_cast<uint64_t>(cfg_.size);
  for (size_t i = 0; i < out.size(); ++i)
    out[i] = static_cast<uint64_t>(pos[i].row) * n + static_cast<uint64_t>(pos[i].col);
}

int32_t DeepSeaEnv::right_action(int env) const {
  if (cfg_.variant == Variant::kPaper) return 1;
  const GridPosition p = positions()[static_cast<size_t>(env)];
  return cell(p.row, p.col).right_action;
}

void DeepSeaEnv::named_actions(std::span<int32_t> out) const {
  for (int i = 0; i < num_envs(); ++i) {
    const int32_t right = right_action(i);
    out[2 * static_cast<size_t>(i)] = 1 - right;  // "down" / "left"
    out[2 * static_cast<size_t>(i) + 1] = right;  // "down-right" / "right"
  }
}

void DeepSeaEnv::one_hot_columns(std::span<int32_t> out) const {
  IGE_ASSERT(cfg_.variant == Variant::kBsuite, "only bsuite's observations are one-hot");
  IGE_ASSERT(out.size() == static_cast<size_t>(num_envs()), "one column per env");
  const auto hot = world().column<OneHotIndex>(agents_);
  for (size_t i = 0; i < out.size(); ++i) out[i] = hot[i].index;
}

std::string DeepSeaEnv::state_text(int env) const {
  GridPosition p = positions()[static_cast<size_t>(env)];
  const int n = cfg_.size;
  std::string s = "Grid size: " + std::to_string(n) + " x " + std::to_string(n) + ". ";
  s += "Agent position: x=" + std::to_string(p.col) + ", y=" + std::to_string(p.row) + ". ";
  s += "Goal position: x=" + std::to_string(n - 1) + ", y=" + std::to_string(n - 1) + ". ";
  s += "Rows left before the bottom row: " + std::to_string(std::max(0, n - 1 - p.row)) + ".";
  return s;
}

}  // namespace ige::deepsea
