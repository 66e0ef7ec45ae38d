# Our loop functions, built against an ARGoS install (pkg-config) and a CPFA-ARGoS build:
#   cmake -S scripts/argos/loop -B BUILD -DCPFA_SRC=... -DCPFA_BUILD=...  (build.sh does it)
cmake_minimum_required(VERSION 3.13)
project(forage_argos_loop CXX)
set(CMAKE_CXX_STANDARD 11)

find_package(PkgConfig REQUIRED)
pkg_check_modules(ARGOS REQUIRED argos3_simulator)
find_path(LUA52_INCLUDE_DIR lua.h PATH_SUFFIXES lua5.2 REQUIRED)

add_library(forage_layout_loop_functions MODULE forage_layout_loop_functions.cpp)
target_include_directories(forage_layout_loop_functions PRIVATE ${CPFA_SRC} ${ARGOS_INCLUDE_DIRS} ${LUA52_INCLUDE_DIR})
target_link_directories(forage_layout_loop_functions PRIVATE ${ARGOS_LIBRARY_DIRS})
target_link_libraries(forage_layout_loop_functions
  ${CPFA_BUILD}/source/CPFA/libCPFA_loop_functions.so
  argos3core_simulator)
