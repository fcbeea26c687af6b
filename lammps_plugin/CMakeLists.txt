# Fragmentation styles for Debian's LAMMPS (29 Sep 2021): a driver `lmp`
# that registers them and otherwise behaves like LAMMPS's own executable, and
# a shared library whose C entry point registers them in an instance made by
# the Python `lammps` module.
#
# With -DFRAGMENT_PLUGIN=ON the same sources instead build
# fragment_styles_plugin.so for `plugin load` in a LAMMPS with the PLUGIN
# package (plugin.cmake; README.md, "On a modern LAMMPS").
cmake_minimum_required(VERSION 3.16)
project(fragment_styles LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are refused: use `make build` or "
                      "cmake -S lammps_plugin -B build")
endif()

# C++17 for std::to_chars (the break record's number formatting)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

set(STYLE_SOURCES
  src/bond_harmonic_break.cpp
  src/pair_hardcore_base.cpp
  src/pair_hardcore_inelastic.cpp
  src/fix_harmonic_break.cpp
  src/pair_hardcore_impulse.cpp
  src/fix_hardcore_impulse.cpp
  src/fix_nve_subcycle.cpp
  src/sparse_pairs.cpp
  src/register_styles.cpp)

# LAMMPS_VERSION_NUMBER for src/lammps_compat.h, yyyymmdd, from a version as
# LAMMPS's CMake files give it: 20210929 (Debian 12) or 2025.7.22.4 (newer)
function(lammps_version_number version out)
  if(version MATCHES "^[0-9][0-9][0-9][0-9][0-9][0-9][0-9][0-9]$")
    set(${out} ${version} PARENT_SCOPE)
  elseif(version MATCHES "^([0-9][0-9][0-9][0-9])\\.([0-9]+)\\.([0-9]+)")
    math(EXPR number "${CMAKE_MATCH_1} * 10000 + ${CMAKE_MATCH_2} * 100 + ${CMAKE_MATCH_3}")
    set(${out} ${number} PARENT_SCOPE)
  else()
    message(FATAL_ERROR "Cannot read the LAMMPS version '${version}'")
  endif()
endfunction()

option(FRAGMENT_PLUGIN "Build fragment_styles_plugin.so for `plugin load` instead" OFF)
if(FRAGMENT_PLUGIN)
  include(${CMAKE_CURRENT_SOURCE_DIR}/plugin.cmake)
  return()
endif()

find_package(LAMMPS REQUIRED)
find_package(MPI REQUIRED COMPONENTS CXX)
lammps_version_number("${LAMMPS_VERSION}" LAMMPS_VERSION_NUMBER)

# Position-independent objects shared by the library and the driver.
add_library(style_objects OBJECT ${STYLE_SOURCES})
set_target_properties(style_objects PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(style_objects BEFORE PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/compat ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(style_objects PUBLIC OMPI_SKIP_MPICXX LAMMPS_SMALLBIG
  LAMMPS_VERSION_NUMBER=${LAMMPS_VERSION_NUMBER})
target_compile_options(style_objects PRIVATE -Wall -Wextra -Wno-unused-parameter)
target_link_libraries(style_objects PUBLIC LAMMPS::lammps MPI::MPI_CXX)

add_library(fragment_styles SHARED $<TARGET_OBJECTS:style_objects>)
target_link_libraries(fragment_styles PUBLIC LAMMPS::lammps MPI::MPI_CXX)

add_executable(lmp src/main.cpp $<TARGET_OBJECTS:style_objects>)
target_include_directories(lmp BEFORE PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/compat ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(lmp PRIVATE OMPI_SKIP_MPICXX LAMMPS_SMALLBIG)
target_link_libraries(lmp PRIVATE LAMMPS::lammps MPI::MPI_CXX)
