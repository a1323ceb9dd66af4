cmake_minimum_required(VERSION 3.18)
project(skinlod LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# System libraries: one clear sentence each when missing, instead of CMake's search report.
find_package(Eigen3 3.3 CONFIG QUIET)
if(NOT TARGET Eigen3::Eigen)
  message(FATAL_ERROR
    "skinlod needs Eigen 3 (headers and CMake config), which was not found. "
    "Install it with:  apt-get install libeigen3-dev")
endif()
# Debian's OpenMesh 9.0 ships a config with targets but no version file: no version argument.
find_package(OpenMesh CONFIG QUIET)
if(NOT TARGET OpenMeshCore OR NOT TARGET OpenMeshTools)
  message(FATAL_ERROR
    "skinlod needs OpenMesh 9 (OpenMeshCore and OpenMeshTools), which was not found. "
    "Install it with:  apt-get install libopenmesh-dev")
endif()

# The core: plain C++ on OpenMesh + Eigen, no Python.
add_library(skinlod_core STATIC
  cpp/skinlod/mesh_build.cc
  cpp/skinlod/pose_quadrics.cc
  cpp/skinlod/posed_flips.cc
  cpp/skinlod/weight_solver.cc
  cpp/skinlod/vertex_fit.cc
  cpp/skinlod/refit.cc
  cpp/skinlod/joint_reduction.cc
  cpp/skinlod/simplify.cc
  cpp/skinlod/stock_decimate.cc
  cpp/skinlod/closest_point.cc
  cpp/skinlod/worker_pool.cc
)
target_include_directories(skinlod_core PUBLIC cpp)
find_package(Threads REQUIRED)
target_link_libraries(skinlod_core PUBLIC Eigen3::Eigen OpenMeshTools OpenMeshCore Threads::Threads)
target_compile_definitions(skinlod_core PUBLIC _USE_MATH_DEFINES)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(skinlod_core PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # The flip kernel's sqrt vectorises only when it need not set errno (its argument is never
  # negative; sqrt rounds the same either way).
  set_source_files_properties(cpp/skinlod/posed_flips.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)
endif()

# The Python extension, only when built by scikit-build-core (or with -DSKINLOD_PYTHON=ON).
if(DEFINED SKBUILD)
  set(SKINLOD_PYTHON ON)
endif()
option(SKINLOD_PYTHON "Build the pybind11 extension" OFF)
if(SKINLOD_PYTHON)
  find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core MODULE cpp/bindings.cpp)
  target_link_libraries(_core PRIVATE skinlod_core)
  # Debian's OpenMesh lives in the system library path; keep that path in the module's RPATH anyway
  # so a non-default prefix (e.g. /usr/local) also loads without LD_LIBRARY_PATH.
  set_target_properties(_core PROPERTIES INSTALL_RPATH_USE_LINK_PATH ON)
  install(TARGETS _core DESTINATION skinlod)

  # What the commands run besides Python: three.js (view, lod --report) and the Khronos glTF Validator
  # (--validate), copied from npm's tools/node_modules (or the sdist's copy of those files) into
  # skinlod/_vendor, so that `pip install skinlod` needs no npm. tools/vendored.txt lists the files.
  set(SKINLOD_NPM_DIR "${CMAKE_CURRENT_SOURCE_DIR}/tools/node_modules" CACHE PATH
      "node_modules folder the wheel's three.js and glTF Validator are copied from")
  option(SKINLOD_REQUIRE_VENDORED "Fail when an npm file the wheel carries is missing (release builds)" OFF)
  file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/tools/vendored.txt" vendored REGEX "^[^#]")
  set(missing "")
  foreach(file IN LISTS vendored)
    if(NOT EXISTS "${SKINLOD_NPM_DIR}/${file}")
      list(APPEND missing "${file}")
    endif()
  endforeach()
  if(missing)
    set(why "npm files missing from ${SKINLOD_NPM_DIR} (run 'npm ci' in tools/, as scripts/dev setup does): ${missing}")
    if(SKINLOD_REQUIRE_VENDORED)
      message(FATAL_ERROR "${why}")
    endif()
    message(WARNING "${why}; this build carries no three.js or glTF Validator: 'skinlod view', 'lod --report' and "
                    "'--validate' will look for them elsewhere (npm)")
  else()
    foreach(file IN LISTS vendored)
      get_filename_component(folder "${file}" DIRECTORY)
      install(FILES "${SKINLOD_NPM_DIR}/${file}" DESTINATION "skinlod/_vendor/${folder}")
    endforeach()
  endif()
endif()
