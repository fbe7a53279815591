# The `ige` Python module: a pybind11 extension (_ige) over the registry's vector envs, plus the
# pure-Python package around it (Gymnasium envs and vector envs), laid out in build/python so
# that `PYTHONPATH=build/python /usr/bin/python3 -c "import ige"` works after the build. For
# Debian's /usr/bin/python3 (another python3 may come first on PATH).
if(IGE_SANITIZE)
  # A sanitized extension cannot load into an unsanitized interpreter.
  message(STATUS "python: not built under IGE_SANITIZE=${IGE_SANITIZE}")
  return()
endif()
if(EXISTS /usr/bin/python3 AND NOT Python_EXECUTABLE)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the ige module is built for")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.9 COMPONENTS Interpreter Development.Module QUIET)
if(Python_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "python: pybind11-dev or python3-dev not found; the ige Python module is not built")
  return()
endif()
pybind11_add_module(_ige NO_EXTRAS module.cpp)  # no LTO or strip: built as the rest
target_link_libraries(_ige PRIVATE ige_scenes)
target_include_directories(_ige PRIVATE ${PROJECT_SOURCE_DIR})
ige_setup_target(_ige)
set(IGE_PYTHON_DIR ${CMAKE_BINARY_DIR}/python/ige)
set_target_properties(_ige PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${IGE_PYTHON_DIR})
file(GLOB IGE_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ige/*.py)
foreach(f ${IGE_PY_SOURCES})
  get_filename_component(n ${f} NAME)
  configure_file(${f} ${IGE_PYTHON_DIR}/${n} COPYONLY)
endforeach()
