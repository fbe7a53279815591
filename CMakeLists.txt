# Thin root: options, dependencies, then one subdirectory per layer in dependency order.
cmake_minimum_required(VERSION 3.22)
project(ige LANGUAGES CXX C VERSION 0.1.0)

option(IGE_BUILD_TESTS "Build the doctest suites" ON)
option(IGE_WERROR "Treat warnings as errors" OFF)
set(IGE_ARCH "native" CACHE STRING "-march= for Release builds (x86-64-v3 for valgrind, which lacks AVX-512)")
set(IGE_SANITIZE "" CACHE STRING "Sanitizer build: '', 'address' (ASan+UBSan) or 'thread' (TSan)")
option(IGE_FUZZ "Clang only: coverage for libFuzzer in every target, and the fuzz_* binaries (scripts/fuzz.sh)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(IGE_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "IGE_FUZZ needs clang (libFuzzer): configure with CXX=clang++ CC=clang")
endif()

find_program(IGE_CCACHE ccache)
if(IGE_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${IGE_CCACHE})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(IgeTarget)

find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
# MPI is optional: on when found (Debian's libopenmpi-dev), off with -DIGE_WITH_MPI=OFF.
option(IGE_WITH_MPI "Use MPI when found (mpirun -np R ige train ...)" ON)
set(IGE_MPI OFF)
if(IGE_WITH_MPI)
  find_package(MPI COMPONENTS C QUIET)
  if(MPI_C_FOUND)
    set(IGE_MPI ON)
  endif()
endif()
message(STATUS "ige: MPI ${IGE_MPI}")

# The ige executable sits at the top of the build tree.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

add_subdirectory(engine)
add_subdirectory(components)
add_subdirectory(systems)
add_subdirectory(scenes)
add_subdirectory(trainers)
add_subdirectory(runner)
add_subdirectory(bench)
add_subdirectory(apps)
add_subdirectory(python)
if(IGE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
