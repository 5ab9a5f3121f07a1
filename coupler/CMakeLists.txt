# cosim::coupler: the condensed multiplier system and (issue 4) the coupler process. It includes no solver
# header: it sees interface-sized vectors and the participants' interface operators only.
find_package(CHOLMOD REQUIRED)
file(GLOB COSIM_COUPLER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_coupler ${COSIM_COUPLER_SOURCES})
add_library(cosim::coupler ALIAS cosim_coupler)
target_include_directories(cosim_coupler PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_coupler PUBLIC cosim::common PRIVATE CHOLMOD::CHOLMOD)

# The coupler executable. (The single-process driver, which links both solver libraries, comes with the
# DEM participant.)
add_executable(coupler app/coupler_main.cpp)
target_link_libraries(coupler PRIVATE cosim::coupler CLI11::CLI11 Threads::Threads)
