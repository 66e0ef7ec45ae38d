# The motion probe, built against an ARGoS install (pkg-config); build.sh does it.
cmake_minimum_required(VERSION 3.13)
project(forage_argos_probe CXX)
set(CMAKE_CXX_STANDARD 11)

find_package(PkgConfig REQUIRED)
pkg_check_modules(ARGOS REQUIRED argos3_simulator)
find_path(LUA52_INCLUDE_DIR lua.h PATH_SUFFIXES lua5.2 REQUIRED)

add_library(motion_probe MODULE motion_probe.cpp)
target_include_directories(motion_probe PRIVATE ${ARGOS_INCLUDE_DIRS} ${LUA52_INCLUDE_DIR})
target_link_directories(motion_probe PRIVATE ${ARGOS_LIBRARY_DIRS})
target_link_libraries(motion_probe argos3core_simulator argos3plugin_simulator_genericrobot)
