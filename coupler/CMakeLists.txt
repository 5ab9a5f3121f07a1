# cosim::coupler: the condensed multiplier system and (issue 4) the coupler process. It includes no solver
# header: it sees interface-sized vectors and the participants' interface operators only.
find_package(CHOLMOD REQUIRED)
file(GLOB COSIM_COUPLER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_coupler ${COSIM_COUPLER_SOURCES})
add_library(cosim::coupler ALIAS cosim_coupler)
target_include_directories(cosim_coupler PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_coupler PUBLIC cosim::common PRIVATE CHOLMOD::CHOLMOD)
