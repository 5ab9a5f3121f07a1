cmake_minimum_required(VERSION 3.20)
project(cosim
  VERSION 0.1.0
  DESCRIPTION "DEM-SEM co-simulation for computational seismology and fracture mechanics"
  LANGUAGES C CXX)  # C is needed by FindHDF5's try-compile

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(COSIM_NATIVE_ARCH "Compile with -march=native (turn off for portable binaries)" ON)
option(COSIM_OPENMP "Use OpenMP threads in the solver kernels" ON)
option(COSIM_BUILD_TESTS "Build the Catch2 test suite" ON)
option(COSIM_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(COSIM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(COSIM_MPI "MPI-parallel solvers (Debian's libopenmpi-dev); off: every run is serial" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

# ---- dependencies (Debian 12 packages; see scripts/install_deps.sh) ----
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(Threads REQUIRED)
find_package(cppzmq REQUIRED)  # target cppzmq (pulls in libzmq; needs pkg-config)
find_package(msgpack QUIET)    # Debian 12 (msgpack-cxx 4.1): package msgpack, target msgpackc-cxx
if(NOT msgpack_FOUND)
  find_package(msgpack-cxx REQUIRED)  # newer upstream releases: package and target msgpack-cxx
endif()
if(COSIM_OPENMP)
  find_package(OpenMP REQUIRED)
endif()
if(COSIM_MPI)
  find_package(MPI REQUIRED COMPONENTS C)
endif()

# ---- common compile settings, applied through an interface target ----
add_library(cosim_options INTERFACE)
add_library(cosim::options ALIAS cosim_options)
target_compile_options(cosim_options INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion>)
if(COSIM_WARNINGS_AS_ERRORS)
  target_compile_options(cosim_options INTERFACE -Werror)
endif()
if(COSIM_NATIVE_ARCH)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native COSIM_HAS_MARCH_NATIVE)
  if(COSIM_HAS_MARCH_NATIVE)
    target_compile_options(cosim_options INTERFACE $<$<CONFIG:Release,RelWithDebInfo>:-march=native>)
  endif()
endif()
target_compile_options(cosim_options INTERFACE $<$<CONFIG:Release>:-O3>)
if(COSIM_SANITIZE)
  # GCC 12 reports many false -Wmaybe-uninitialized under the sanitizers' instrumentation (inside libstdc++).
  # -O1 (the optimisation level the sanitizers' documentation suggests; the last -O wins over the -O3 above):
  # the instrumented build compiles in half the time of -O3 (35 s against 16 s for sem_model.cpp), which keeps
  # CI's second build short; the sanitized tests are the unit, transport and bad-input cases, not the long runs.
  target_compile_options(cosim_options INTERFACE -O1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                         $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  target_link_options(cosim_options INTERFACE -fsanitize=address,undefined)
endif()
if(COSIM_OPENMP)
  target_link_libraries(cosim_options INTERFACE OpenMP::OpenMP_CXX)
  target_compile_definitions(cosim_options INTERFACE COSIM_HAVE_OPENMP=1)
endif()

# ---- the libraries and their dependency direction (kept: checked below at configure time) ----
#   cosim::common   configuration, materials, sources, integrator, output, analytic solutions   (no project dependency)
#   cosim::runtime  the coupling runtime: protocol, transports, session, the solvers' time loop  -> common
#   cosim::sem, cosim::dem   the solvers (their kernels include common only; their participants -> runtime)
#   cosim::coupler  the condensed system and the coupler's loop                                  -> runtime
# A solver never includes the other solver or the coupler; the coupler's library includes no solver (only its
# single-process application links both solvers).
function(cosim_check_includes folder)
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${folder}/*.cpp ${PROJECT_SOURCE_DIR}/${folder}/*.hpp)
  foreach(source IN LISTS sources)
    foreach(forbidden IN LISTS ARGN)
      file(STRINGS ${source} hits REGEX "#include \"cosim/${forbidden}/")
      if(hits)
        message(FATAL_ERROR "${source} includes cosim/${forbidden}/, against the dependency direction stated in "
                            "the top-level CMakeLists.txt: ${hits}")
      endif()
    endforeach()
  endforeach()
endfunction()
cosim_check_includes(common/include runtime sem dem coupler)
cosim_check_includes(common/src runtime sem dem coupler)
cosim_check_includes(common/runtime sem dem coupler)
cosim_check_includes(sem_solver dem coupler)
cosim_check_includes(dem_solver sem coupler)
cosim_check_includes(coupler/src sem dem)
cosim_check_includes(coupler/include sem dem)

add_subdirectory(common)
add_subdirectory(sem_solver)
add_subdirectory(dem_solver)
add_subdirectory(coupler)

if(COSIM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
