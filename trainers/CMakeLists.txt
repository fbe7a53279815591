# ige_trainers: PPO, the Eigen MLP and Adam, normalisers, intrinsic rewards (count, ICM, RND,
# IGE-LLM), the LLM-argmax policies, evaluation and checkpoints. Sees scenes only through VecEnv.
add_library(ige_trainers mlp.cpp policy.cpp config.cpp intrinsic.cpp rollout.cpp encoding.cpp
            learner.cpp evaluate.cpp collect.cpp ppo.cpp llm_policy.cpp checkpoint.cpp ratings.cpp)
target_include_directories(ige_trainers PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_trainers PUBLIC ige_engine ige_llm nlohmann_json::nlohmann_json)
ige_setup_target(ige_trainers)
# Adam's loop vectorises only when sqrt need not set errno (its argument is never negative).
set_source_files_properties(mlp.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
