# The C++ core alone on a dumped input, for instruction-count profiles (valgrind --tool=callgrind),
# which stay stable on a shared machine where timings do not. See bench/profile/dump_input.py.
#   cmake -S bench/profile -B /tmp/skinlod-profile && cmake --build /tmp/skinlod-profile
cmake_minimum_required(VERSION 3.18)
project(skinlod_profile CXX)
set(CMAKE_CXX_STANDARD 17)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
get_filename_component(REPO ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)
find_package(Eigen3 CONFIG REQUIRED)
find_package(OpenMesh CONFIG REQUIRED)
find_package(Threads REQUIRED)
file(GLOB CORE ${REPO}/cpp/skinlod/*.cc)
add_executable(core_driver core_driver.cc ${CORE})
set_source_files_properties(${REPO}/cpp/skinlod/posed_flips.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)  # as the extension
target_include_directories(core_driver PRIVATE ${REPO}/cpp)
target_link_libraries(core_driver Eigen3::Eigen OpenMeshTools OpenMeshCore Threads::Threads)
target_compile_definitions(core_driver PRIVATE _USE_MATH_DEFINES)
target_compile_options(core_driver PRIVATE -g)  # symbols for callgrind_annotate; same -O3 as the extension
