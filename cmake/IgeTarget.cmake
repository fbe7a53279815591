# ige_setup_target(<target>): the C++ standard, warnings and sanitizers for every target.
function(ige_setup_target target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  set_target_properties(${target} PROPERTIES CXX_EXTENSIONS OFF POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)
  # GCC 12's avx512fintrin.h makes its "undefined" vectors by self-initialisation (__m512 __Y =
  # __Y), so every Eigen kernel inlined under -march=native with AVX-512 warns
  # -Wmaybe-uninitialized inside that header (GCC bug 105593, fixed in GCC 13): about 600 lines
  # of a clean build, none about our code. Off for GCC < 13 only; -Wall keeps -Wuninitialized.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
  if(IGE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(CMAKE_BUILD_TYPE STREQUAL "Release" OR CMAKE_BUILD_TYPE STREQUAL "RelWithDebInfo")
    target_compile_options(${target} PRIVATE -march=${IGE_ARCH})
  endif()
  if(IGE_SANITIZE STREQUAL "address")
    target_compile_options(${target} PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  elseif(IGE_SANITIZE STREQUAL "thread")
    target_compile_options(${target} PUBLIC -fsanitize=thread -fno-omit-frame-pointer)
    target_link_options(${target} PUBLIC -fsanitize=thread)
  elseif(NOT IGE_SANITIZE STREQUAL "")
    message(FATAL_ERROR "IGE_SANITIZE must be '', 'address' or 'thread', not '${IGE_SANITIZE}'")
  endif()
  if(IGE_FUZZ)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()

# ige_add_optional_subdirs(<dir>...): add the subfolders that exist, so layers can grow one folder
# at a time without editing their parent.
function(ige_add_optional_subdirs)
  foreach(dir ${ARGN})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endforeach()
endfunction()
