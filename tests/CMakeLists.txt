# Test time limits, scaled for slow builds (the sanitizers: scripts/sanitize.sh passes 6).
set(IGE_TEST_TIMEOUT_SCALE 1 CACHE STRING "multiplier of every test's time limit")
math(EXPR IGE_TIMEOUT_300 "300 * ${IGE_TEST_TIMEOUT_SCALE}")
math(EXPR IGE_TIMEOUT_600 "600 * ${IGE_TEST_TIMEOUT_SCALE}")

# One doctest binary per layer, mirroring the tree; helpers in common/.
find_package(doctest REQUIRED)
add_library(ige_test_main STATIC common/doctest_main.cpp)
target_link_libraries(ige_test_main PUBLIC doctest::doctest ige_engine)
target_include_directories(ige_test_main PUBLIC ${PROJECT_SOURCE_DIR})
ige_setup_target(ige_test_main)

# ige_add_test_binary(<name> <folder> <libs...>): every *.cpp under tests/<folder> in one binary.
function(ige_add_test_binary name folder)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(${name} ${srcs})
  target_link_libraries(${name} PRIVATE ige_test_main ${ARGN})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  ige_setup_target(${name})
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES TIMEOUT ${IGE_TIMEOUT_300} ENVIRONMENT "IGE_BINARY_DIR=${CMAKE_BINARY_DIR}")
endfunction()

ige_add_test_binary(test_engine engine ige_engine)
ige_add_test_binary(test_scenes scenes ige_scenes)
foreach(layer systems trainers)
  set(libs ige_scenes)
  foreach(lib ige_trainers ige_llm ige_render ige_vision ige_physics)
    if(TARGET ${lib})
      list(APPEND libs ${lib})
    endif()
  endforeach()
  ige_add_test_binary(test_${layer} ${layer} ${libs})
endforeach()
ige_add_test_binary(test_runner runner ige_runner)

# Command-line checks: the built `ige` against reference models and expected errors.
find_program(IGE_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(IGE_PYTHON3)
  file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/test_*.py)
  foreach(t ${cli_tests})
    get_filename_component(tname ${t} NAME_WE)
    add_test(NAME apps_${tname} COMMAND ${IGE_PYTHON3} ${t} $<TARGET_FILE:ige>
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    # IGE_SANITIZE: the build's sanitizer ("", address, thread), for checks a sanitizer cannot run;
    # IGE_TEST_TIMEOUT_SCALE: the multiplier of the scripts' own time limits on one command.
    set_tests_properties(apps_${tname} PROPERTIES TIMEOUT ${IGE_TIMEOUT_600}
                         ENVIRONMENT "IGE_SANITIZE=${IGE_SANITIZE};IGE_TEST_TIMEOUT_SCALE=${IGE_TEST_TIMEOUT_SCALE}")
  endforeach()
endif()

# The documentation (tests/docs): docs/cli.md is this build's --help, relative links resolve, no
# machine-local paths, and the `sh test` code blocks of README.md and docs/ run and exit 0.
if(IGE_PYTHON3)
  add_test(NAME docs_test_docs
           COMMAND ${IGE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/docs/test_docs.py $<TARGET_FILE:ige>
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(docs_test_docs PROPERTIES TIMEOUT ${IGE_TIMEOUT_600}
                       ENVIRONMENT "IGE_TEST_TIMEOUT_SCALE=${IGE_TEST_TIMEOUT_SCALE}")
endif()

# scripts/ (tests/scripts): the results scripts' statistics against known cases; exit 77 (skipped)
# without numpy.
if(IGE_PYTHON3)
  file(GLOB script_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_*.py)
  foreach(t ${script_tests})
    get_filename_component(tname ${t} NAME_WE)
    add_test(NAME scripts_${tname} COMMAND ${IGE_PYTHON3} ${t} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(scripts_${tname} PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
  endforeach()
endif()

# MPI (built with it and mpiexec found): 2 ranks against one process (tests/mpi).
if(IGE_PYTHON3 AND IGE_MPI AND MPIEXEC_EXECUTABLE)
  add_test(NAME mpi_test_mpi
           COMMAND ${IGE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/mpi/test_mpi.py $<TARGET_FILE:ige>
                   ${MPIEXEC_EXECUTABLE}
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(mpi_test_mpi PROPERTIES TIMEOUT ${IGE_TIMEOUT_600})
endif()

# The Python module (python/): Gymnasium's checks, zero-copy buffers, auto-reset, bad input.
if(IGE_PYTHON3 AND TARGET _ige)
  add_test(NAME python_test_module
           COMMAND ${IGE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_module.py
                   ${CMAKE_BINARY_DIR}/python $<TARGET_FILE:ige>
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_test_module PROPERTIES TIMEOUT ${IGE_TIMEOUT_600} SKIP_RETURN_CODE 77)
  # The run library's Python face: in-process training, Ctrl-C and resume, ige.Policy, policy.npz.
  add_test(NAME python_test_run
           COMMAND ${IGE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_run.py
                   ${CMAKE_BINARY_DIR}/python $<TARGET_FILE:ige>
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_test_run PROPERTIES TIMEOUT ${IGE_TIMEOUT_600}
                       ENVIRONMENT "IGE_TEST_TIMEOUT_SCALE=${IGE_TEST_TIMEOUT_SCALE}")
endif()

# examples/ run with small budgets: PPO in PyTorch over ige.vector, a local rater server behind
# --llm openai, ROMAN's train/eval/render script. Exit 77 (skipped) without PyTorch or the module.
if(IGE_PYTHON3)
  add_test(NAME examples_test_examples
           COMMAND ${IGE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/examples/test_examples.py
                   $<TARGET_FILE:ige> ${CMAKE_BINARY_DIR}/python
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(examples_test_examples PROPERTIES TIMEOUT ${IGE_TIMEOUT_600}
                       SKIP_RETURN_CODE 77
                       ENVIRONMENT "IGE_TEST_TIMEOUT_SCALE=${IGE_TEST_TIMEOUT_SCALE}")
endif()

# Fuzz targets (tests/fuzz/fuzz_*.cpp): the normal suite replays each one's corpus and the crashes
# it found (tests/fuzz/corpus/TARGET/) through replay_main.cpp; a clang build with -DIGE_FUZZ=ON
# also links them with libFuzzer (scripts/fuzz.sh).
set(fuzz_libs_reply ige_llm)
set(fuzz_libs_config ige_trainers)
set(fuzz_libs_urdf ige_physics)
set(fuzz_libs_checkpoint ige_trainers)
set(fuzz_libs_resume ige_trainers ige_llm ige_scenes)
foreach(t reply config urdf checkpoint resume)
  set(ok TRUE)
  foreach(lib ${fuzz_libs_${t}})
    if(NOT TARGET ${lib})
      set(ok FALSE)
    endif()
  endforeach()
  if(NOT ok)
    continue()
  endif()
  add_executable(fuzz_replay_${t} fuzz/fuzz_${t}.cpp fuzz/replay_main.cpp)
  target_link_libraries(fuzz_replay_${t} PRIVATE ${fuzz_libs_${t}})
  target_include_directories(fuzz_replay_${t} PRIVATE ${PROJECT_SOURCE_DIR})
  set_target_properties(fuzz_replay_${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  ige_setup_target(fuzz_replay_${t})
  add_test(NAME fuzz_${t} COMMAND fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${t})
  set_tests_properties(fuzz_${t} PROPERTIES TIMEOUT ${IGE_TIMEOUT_300})
  if(IGE_FUZZ)
    add_executable(fuzz_${t} fuzz/fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${fuzz_libs_${t}})
    target_include_directories(fuzz_${t} PRIVATE ${PROJECT_SOURCE_DIR})
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
    ige_setup_target(fuzz_${t})
  endif()
endforeach()
