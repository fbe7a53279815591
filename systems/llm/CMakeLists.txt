# ige_llm: phi(s) prompts, the reply parser, the rater backends (offline rules, OpenAI-compatible
# HTTP via libcurl, replay) and the SQLite dictionary. The only user of SQLite and libcurl.
find_package(PkgConfig REQUIRED)
pkg_check_modules(IGE_SQLITE REQUIRED IMPORTED_TARGET sqlite3)
find_package(CURL REQUIRED)
add_library(ige_llm prompt.cpp reply.cpp rules_rater.cpp openai_rater.cpp dictionary.cpp
            rating_service.cpp prefill.cpp)
target_include_directories(ige_llm PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_llm PUBLIC ige_engine PRIVATE PkgConfig::IGE_SQLITE CURL::libcurl
                      nlohmann_json::nlohmann_json)
ige_setup_target(ige_llm)
