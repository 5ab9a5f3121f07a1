# cosim::sem: 2-D P-SV spectral-element elastodynamics (GLL basis, lumped mass, matrix-free stiffness,
# Stacey absorbing edges) and its central-difference driver.
file(GLOB COSIM_SEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_sem ${COSIM_SEM_SOURCES})
add_library(cosim::sem ALIAS cosim_sem)
target_include_directories(cosim_sem PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_sem PUBLIC cosim::runtime)
# METIS (Debian's libmetis-dev) partitions Gmsh meshes over MPI ranks (mesh_partition.cpp).
if(COSIM_MPI)
  find_path(METIS_INCLUDE_DIR metis.h REQUIRED)
  find_library(METIS_LIBRARY metis REQUIRED)
  target_include_directories(cosim_sem PRIVATE ${METIS_INCLUDE_DIR})
  target_link_libraries(cosim_sem PRIVATE ${METIS_LIBRARY})
  set_source_files_properties(src/mesh_partition.cpp PROPERTIES COMPILE_DEFINITIONS COSIM_HAVE_METIS=1)
endif()

add_executable(sem_solver app/sem_solver_main.cpp)
target_link_libraries(sem_solver PRIVATE cosim::sem)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/sem_bench.cpp)
  add_executable(sem_bench bench/sem_bench.cpp)
  target_link_libraries(sem_bench PRIVATE cosim::sem CLI11::CLI11)
endif()

# GCC 12 reports false "may be used uninitialized" warnings inside its own AVX-512 intrinsic headers when the
# 4-wide vector-extension kernel is compiled with -march=native on AVX-512 machines (the warning points into
# avx512fintrin.h, not into our code). Silence that one warning for the kernel's translation unit only.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/elastic_operator.cpp PROPERTIES COMPILE_OPTIONS "-Wno-maybe-uninitialized")
endif()
