# ige_runner: the run library. A run as one object below the command line (spec and resolve,
# assemble, record, summarize), evaluation, the experiment and robustness grids and their plots;
# apps/, bench/ and python/ are its faces.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)  # policy.npz (Debian's libzip-dev)

# The version and git commit, read at every build (cmake/version.cmake rewrites the file only
# when they change, so an unchanged commit rebuilds nothing).
set(IGE_VERSION_CPP ${CMAKE_CURRENT_BINARY_DIR}/version.cpp)
add_custom_target(ige_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${IGE_VERSION_CPP}
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${IGE_VERSION_CPP}
  COMMENT "ige: version and git commit")

add_library(ige_runner spec.cpp metrics.cpp npz.cpp record.cpp training.cpp progress.cpp
            evaluation.cpp film.cpp experiment.cpp robustness.cpp plot.cpp stats.cpp ${IGE_VERSION_CPP})
add_dependencies(ige_runner ige_version)
target_include_directories(ige_runner PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_runner PUBLIC ige_scenes ige_trainers ige_llm ige_render
                      nlohmann_json::nlohmann_json PRIVATE PkgConfig::LIBZIP)
if(TARGET ige_vision)  # runner/film.cpp: ROMAN's own camera (--camera robot)
  target_link_libraries(ige_runner PUBLIC ige_vision)
  target_compile_definitions(ige_runner PRIVATE IGE_ROMAN_VISION)
endif()
ige_setup_target(ige_runner)
