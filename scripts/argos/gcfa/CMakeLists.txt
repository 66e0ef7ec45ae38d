# The GCFA controller and its loop functions, built against an ARGoS install (pkg-config),
# a CPFA-ARGoS build and our layout loop functions (scripts/argos/loop):
#   cmake -S scripts/argos/gcfa -B BUILD -DCPFA_SRC=... -DCPFA_BUILD=... -DLOOP_BUILD=...
# (build.sh does it). One library holds both; an experiment names it twice.
cmake_minimum_required(VERSION 3.13)
project(forage_argos_gcfa CXX)
set(CMAKE_CXX_STANDARD 11)

find_package(PkgConfig REQUIRED)
pkg_check_modules(ARGOS REQUIRED argos3_simulator)
find_path(LUA52_INCLUDE_DIR lua.h PATH_SUFFIXES lua5.2 REQUIRED)

add_library(forage_gcfa MODULE gcfa_controller.cpp gcfa_loop_functions.cpp time_use.cpp visit_grid.cpp)
target_include_directories(forage_gcfa PRIVATE
  ${CPFA_SRC} ${CMAKE_CURRENT_SOURCE_DIR}/../loop ${ARGOS_INCLUDE_DIRS} ${LUA52_INCLUDE_DIR})
target_link_directories(forage_gcfa PRIVATE ${ARGOS_LIBRARY_DIRS})
target_link_libraries(forage_gcfa
  ${LOOP_BUILD}/libforage_layout_loop_functions.so
  ${CPFA_BUILD}/source/CPFA/libCPFA_controller.so
  ${CPFA_BUILD}/source/CPFA/libCPFA_loop_functions.so
  argos3core_simulator)
