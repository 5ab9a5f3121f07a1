find_package(Catch2 2 REQUIRED)
include(Catch)

# One test executable per source folder; tests mirror the source tree (tests/<folder>/test_*.cpp).
function(cosim_add_test_folder folder)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  if(NOT sources)
    return()
  endif()
  # CTest cuts a discovered test's name at ';' (a list separator), and the cut name then runs no test at all
  # and passes: refuse such names here.
  foreach(source IN LISTS sources)
    file(STRINGS ${source} bad_names REGEX "TEST_CASE\\(\"[^\"]*;")
    if(bad_names)
      message(FATAL_ERROR "${source}: a TEST_CASE name holds ';', which CTest cuts there (the test would not run): ${bad_names}")
    endif()
  endforeach()
  string(REPLACE "/" "_" target test_${folder})
  add_executable(${target} ${CMAKE_CURRENT_SOURCE_DIR}/catch_main.cpp ${sources})
  target_link_libraries(${target} PRIVATE ${ARGN} Catch2::Catch2)
  target_compile_definitions(${target} PRIVATE
    COSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}" COSIM_BINARY_DIR="${CMAKE_BINARY_DIR}"
    COSIM_MPIEXEC="${MPIEXEC_EXECUTABLE}")  # the MPI runs' tests (tests/support/mpi_runs.hpp); empty without MPI
  # Test cases tagged [slow] are not registered with CTest: run them with `build/bin/test_<folder> "[slow]"`.
  # One OpenMP thread per test process: CTest runs several test processes at once.
  catch_discover_tests(${target} TEST_SPEC "~[slow]" PROPERTIES TIMEOUT 900 ENVIRONMENT "OMP_NUM_THREADS=1")
endfunction()

# test_common writes material grids with the HDF5 C++ API (tests/support/material_grid_file.hpp).
cosim_add_test_folder(common cosim::common hdf5::hdf5_cpp hdf5::hdf5)
# test_common_runtime also writes raw MessagePack (as a participant in another language would) to test the decoder.
if(TARGET msgpackc-cxx)
  cosim_add_test_folder(common/runtime cosim::runtime msgpackc-cxx)
else()
  cosim_add_test_folder(common/runtime cosim::runtime msgpack-cxx)
endif()
cosim_add_test_folder(sem_solver cosim::sem hdf5::hdf5_cpp hdf5::hdf5)
# The assembled reference operator and the lattice's Rayleigh eigenproblem (Eigen, -march=native on AVX-512
# machines): GCC 12's false "may be used uninitialized" inside its own avx512fintrin.h, as for
# sem_solver/src/elastic_operator.cpp.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(sem_solver/test_operator.cpp dem_solver/test_rayleigh_dispersion.cpp
                              PROPERTIES COMPILE_OPTIONS "-Wno-maybe-uninitialized")
endif()
# HDF5: the MPI runs' files (support/mpi_runs.hpp, test_coupled_mpi.cpp).
cosim_add_test_folder(coupler cosim::coupler cosim::sem cosim::dem hdf5::hdf5_cpp hdf5::hdf5)
# The DEM's explosive-source test compares it with the SEM run of the same problem: both solvers are linked. HDF5:
# the material grids (support/material_grid_file.hpp) and the MPI test's run files (test_dem_mpi.cpp).
cosim_add_test_folder(dem_solver cosim::dem cosim::sem hdf5::hdf5_cpp hdf5::hdf5)

# Tests that run the executables (bad input, --help) need them built.
add_dependencies(test_sem_solver sem_solver)
add_dependencies(test_common lamb_analytic layered_analytic)

# The coupler's tests start real processes: the coupler, sem_solver and a stand-in participant.
add_executable(point_masses_participant coupler/point_masses_participant.cpp)
target_link_libraries(point_masses_participant PRIVATE cosim::runtime CLI11::CLI11)
# Its arithmetic is exactly what its source says (no a*b + c fused into one FMA, which -march=native allows), so
# that the same model in another language (tests/coupler/point_masses_participant.py) can give the same bits.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(point_masses_participant PRIVATE -ffp-contract=off)
endif()
add_dependencies(test_coupler coupler sem_solver point_masses_participant)
# The same participant in Python (tests/coupler/point_masses_participant.py): Debian's interpreter, which has
# python3-zmq and python3-msgpack (a pyenv or venv interpreter on PATH usually has not).
set(COSIM_TEST_PYTHON /usr/bin/python3 CACHE FILEPATH "Python (>= 3.11, with zmq and msgpack) for the Python participant's test")
target_compile_definitions(test_coupler PRIVATE COSIM_TEST_PYTHON="${COSIM_TEST_PYTHON}")
# The gridded example's test makes its grid with scripts/make_material_grid.py (python3-h5py, python3-numpy).
target_compile_definitions(test_sem_solver PRIVATE COSIM_TEST_PYTHON="${COSIM_TEST_PYTHON}")
add_dependencies(test_dem_solver dem_solver dem_calibrate)
add_dependencies(test_coupler dem_solver)

# The generated results table (docs/RESULTS.md, scripts/make_results.py): its --check mode on records written by
# the test itself (a tampered value, a missing record, no records, a key recorded twice must fail it).
add_test(NAME "make_results.py --check: fails on a changed value, a missing or duplicated record, no records"
         COMMAND ${COSIM_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_make_results.py)
