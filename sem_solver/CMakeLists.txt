# cosim::sem: 2-D P-SV spectral-element elastodynamics (GLL basis, lumped mass, matrix-free stiffness,
# Stacey absorbing edges) and its central-difference driver.
file(GLOB COSIM_SEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_sem ${COSIM_SEM_SOURCES})
add_library(cosim::sem ALIAS cosim_sem)
target_include_directories(cosim_sem PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_sem PUBLIC cosim::common)

add_executable(sem_solver app/sem_solver_main.cpp)
target_link_libraries(sem_solver PRIVATE cosim::sem CLI11::CLI11)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/sem_bench.cpp)
  add_executable(sem_bench bench/sem_bench.cpp)
  target_link_libraries(sem_bench PRIVATE cosim::sem CLI11::CLI11)
endif()
