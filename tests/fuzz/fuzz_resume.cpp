// Fuzz target: the resume file (`ige train --resume`, DIR/checkpoint/resume.bin) on any bytes,
// read into a small DeepSea IGE + count trainer. Bad input must be a UsageError.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string_view>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "scenes/deepsea/deepsea.hpp"
#include "systems/llm/rating_service.hpp"
#include "trainers/ppo.hpp"
#include "trainers/ratings.hpp"

namespace {
struct Rig {
  ige::Executor exec{1};
  ige::deepsea::Config dc;
  std::unique_ptr<ige::deepsea::DeepSeaEnv> env;
  std::unique_ptr<ige::llm::RatingService> ratings;
  std::unique_ptr<ige::train::PpoTrainer> trainer;
  Rig() {
    dc.size = 4;
    env = std::make_unique<ige::deepsea::DeepSeaEnv>(dc, 4, exec);
    ige::train::TrainConfig c;
    c.ppo.num_envs = 4;
    c.ppo.rollout_steps = 4;
    c.intrinsic.method = "ige+count";
    c.ppo.hidden = {4};
    c.threads = 1;
    ratings = ige::train::make_rating_service(c.llm, env->task(),
                                              ige::deepsea::scene_info().rules({}), "", false, 1);
    auto modules = ige::train::make_modules(c, static_cast<int>(env->obs_dim()),
                                            env->action_space().n, ratings.get());
    trainer = std::make_unique<ige::train::PpoTrainer>(*env, nullptr, c, exec, std::move(modules),
                                                       ratings.get());
    // IGE_FUZZ_RESUME_SEED=FILE: write a real resume file of this rig (a corpus seed) and stop.
    if (const char* out = std::getenv("IGE_FUZZ_RESUME_SEED")) {
      c.env_steps = 64;
      ige::train::PpoTrainer t(*env, nullptr, c, exec,
                               ige::train::make_modules(c, static_cast<int>(env->obs_dim()),
                                                        env->action_space().n, ratings.get()),
                               ratings.get());
      ige::train::PpoTrainer::Hooks hooks;
      hooks.on_boundary = [&](int64_t u) {
        if (u != 2) return;
        ige::ByteWriter w;
        t.save_state(w);
        std::ofstream(out, std::ios::binary) << w.data();
      };
      t.train(hooks);
      std::exit(0);
    }
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static Rig rig;
  try {
    ige::ByteReader r(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.bin");
    rig.trainer->load_state(r);
  } catch (const ige::UsageError&) {
  }
  return 0;
}
