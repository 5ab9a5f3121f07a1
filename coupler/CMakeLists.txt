# cosim::coupler: the condensed multiplier system and (issue 4) the coupler process. It includes no solver
# header: it sees interface-sized vectors and the participants' interface operators only.
find_package(CHOLMOD REQUIRED)
file(GLOB COSIM_COUPLER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_coupler ${COSIM_COUPLER_SOURCES})
add_library(cosim::coupler ALIAS cosim_coupler)
target_include_directories(cosim_coupler PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_coupler PUBLIC cosim::runtime PRIVATE CHOLMOD::CHOLMOD)

# The coupler executable. Its single-process driver (app/single_process.cpp) is the one place that links both
# solver libraries: `coupler run --single-process` runs the participants' command lines in threads.
add_executable(coupler app/coupler_main.cpp app/single_process.cpp)
target_link_libraries(coupler PRIVATE cosim::coupler cosim::sem cosim::dem CLI11::CLI11 Threads::Threads)

# Round-trip latency of one coupling exchange over each transport (a benchmark, not a test).
add_executable(exchange_bench bench/exchange_bench.cpp)
target_link_libraries(exchange_bench PRIVATE cosim::runtime CLI11::CLI11 Threads::Threads)

# GCC 12's false "may be used uninitialized" inside its own avx512fintrin.h for Eigen's dense products with
# -march=native on AVX-512 machines (as for sem_solver/src/elastic_operator.cpp).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(src/condensed_system.cpp PROPERTIES COMPILE_OPTIONS "-Wno-maybe-uninitialized")
endif()
