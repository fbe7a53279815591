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
  set_tests_properties(${name} PROPERTIES TIMEOUT 300 ENVIRONMENT "IGE_BINARY_DIR=${CMAKE_BINARY_DIR}")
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

# Command-line checks: the built `ige` against reference models and expected errors.
find_program(IGE_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(IGE_PYTHON3)
  file(GLOB cli_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/test_*.py)
  foreach(t ${cli_tests})
    get_filename_component(tname ${t} NAME_WE)
    add_test(NAME apps_${tname} COMMAND ${IGE_PYTHON3} ${t} $<TARGET_FILE:ige>
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(apps_${tname} PROPERTIES TIMEOUT 600)
  endforeach()
endif()

# The Python module (python/): Gymnasium's checks, zero-copy buffers, auto-reset, bad input.
if(IGE_PYTHON3 AND TARGET _ige)
  add_test(NAME python_test_module
           COMMAND ${IGE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_module.py
                   ${CMAKE_BINARY_DIR}/python $<TARGET_FILE:ige>
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_test_module PROPERTIES TIMEOUT 600)
endif()
