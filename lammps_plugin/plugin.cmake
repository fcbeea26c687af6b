# fragment_styles_plugin.so: the styles of STYLE_SOURCES (the same files as
# Debian's build) with the entry point src/plugin.cpp, for `plugin load` in
# a LAMMPS with the PLUGIN package. Included by CMakeLists.txt when
# FRAGMENT_PLUGIN is ON.
#
# A plugin must be compiled against the headers of the very LAMMPS that
# loads it, with the same MPI and integer sizes. Either
#   -DLAMMPS_PYTHON=<python>  a Python whose `lammps` module is that LAMMPS,
#                             with its headers, as the PyPI wheel has them
#                             (include/lammps in the package), MPI headers
#                             in <sys.prefix>/include (the PyPI mpich); or
#   -DLAMMPS_INCLUDE_DIR=<dir with lammps.h> -DLAMMPS_VERSION_NUMBER=yyyymmdd
#   -DMPI_INCLUDE_DIR=<dir with the mpi.h of LAMMPS's MPI library>.
# The plugin links neither LAMMPS nor MPI: it uses those of the program
# that loads it, and refuses one that does not match (src/plugin.cpp).

set(LAMMPS_PYTHON "" CACHE FILEPATH "Python whose lammps module is the LAMMPS to build for")
set(LAMMPS_INCLUDE_DIR "" CACHE PATH "Directory with that LAMMPS's lammps.h")
set(LAMMPS_VERSION_NUMBER "" CACHE STRING "Its release as yyyymmdd")
set(MPI_INCLUDE_DIR "" CACHE PATH "Directory with the mpi.h of that LAMMPS's MPI library")
set(LAMMPS_SIZES "LAMMPS_SMALLBIG" CACHE STRING
  "Integer sizes of that LAMMPS: LAMMPS_SMALLBIG, LAMMPS_BIGBIG or LAMMPS_SMALLSMALL")

if(LAMMPS_PYTHON)
  # what the Python module knows; a value given on the command line wins
  execute_process(
    COMMAND ${LAMMPS_PYTHON} -c
      "import os, sys, lammps; print(os.path.dirname(lammps.__file__)); print(lammps.__version__); print(sys.prefix)"
    OUTPUT_VARIABLE found RESULT_VARIABLE status ERROR_VARIABLE problem
    OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "${LAMMPS_PYTHON} cannot import lammps:\n${problem}")
  endif()
  string(REPLACE "\n" ";" found "${found}")
  list(GET found 0 package_dir)
  list(GET found 1 python_version)
  list(GET found 2 python_prefix)
  if(NOT LAMMPS_INCLUDE_DIR)
    set(LAMMPS_INCLUDE_DIR "${package_dir}/include/lammps")
  endif()
  if(NOT LAMMPS_VERSION_NUMBER)
    set(LAMMPS_VERSION_NUMBER "${python_version}")
  endif()
  if(NOT MPI_INCLUDE_DIR)
    set(MPI_INCLUDE_DIR "${python_prefix}/include")
  endif()
endif()

if(NOT EXISTS "${LAMMPS_INCLUDE_DIR}/lammps.h")
  message(FATAL_ERROR "No lammps.h in LAMMPS_INCLUDE_DIR='${LAMMPS_INCLUDE_DIR}': give "
    "-DLAMMPS_PYTHON=<python with the lammps module> or -DLAMMPS_INCLUDE_DIR")
endif()
if(NOT EXISTS "${MPI_INCLUDE_DIR}/mpi.h")
  message(FATAL_ERROR "No mpi.h in MPI_INCLUDE_DIR='${MPI_INCLUDE_DIR}': give the headers "
    "of the MPI library that LAMMPS is linked to (MPICH for the PyPI wheel: pip install mpich)")
endif()
lammps_version_number("${LAMMPS_VERSION_NUMBER}" LAMMPS_VERSION_NUMBER)

# the version as LAMMPS prints it, "22 Jul 2025", for the plugin's record
string(SUBSTRING "${LAMMPS_VERSION_NUMBER}" 0 4 year)
string(SUBSTRING "${LAMMPS_VERSION_NUMBER}" 4 2 month)
string(SUBSTRING "${LAMMPS_VERSION_NUMBER}" 6 2 day)
math(EXPR month "${month} - 1")
math(EXPR day "${day}")
set(months Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec)
list(GET months ${month} month)
set(version_string "${day} ${month} ${year}")
message(STATUS "fragment_styles_plugin for LAMMPS ${version_string} (${LAMMPS_INCLUDE_DIR}), "
  "mpi.h from ${MPI_INCLUDE_DIR}")

add_library(fragment_styles_plugin MODULE ${STYLE_SOURCES} src/plugin.cpp)
set_target_properties(fragment_styles_plugin PROPERTIES PREFIX "" SUFFIX ".so")
# the LAMMPS headers before any system copy; no compat/: that is for
# Debian's headers, which lack their fmt library
target_include_directories(fragment_styles_plugin BEFORE PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/src ${LAMMPS_INCLUDE_DIR} ${MPI_INCLUDE_DIR})
target_compile_definitions(fragment_styles_plugin PRIVATE ${LAMMPS_SIZES}
  OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX
  LAMMPS_VERSION_NUMBER=${LAMMPS_VERSION_NUMBER}
  FRAGMENT_LAMMPS_VERSION="${version_string}")
target_compile_options(fragment_styles_plugin PRIVATE -Wall -Wextra -Wno-unused-parameter)
