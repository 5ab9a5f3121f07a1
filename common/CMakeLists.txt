# cosim::common: configuration, material, sources, receivers, errors, logging, HDF5/CSV output,
# Lamb's analytic solution. Everything the solvers and the coupler share.
file(GLOB COSIM_COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_common ${COSIM_COMMON_SOURCES})
add_library(cosim::common ALIAS cosim_common)
target_include_directories(cosim_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_common
  PUBLIC cosim::options Eigen3::Eigen tomlplusplus::tomlplusplus
  PRIVATE hdf5::hdf5_cpp hdf5::hdf5 CLI11::CLI11)
# The wire format and the transports are implementation details: only protocol.cpp and the transport
# sources include msgpack.hpp / zmq.hpp, so both stay PRIVATE (physics code cannot include them).
if(TARGET msgpackc-cxx)
  target_link_libraries(cosim_common PRIVATE msgpackc-cxx cppzmq)
else()
  target_link_libraries(cosim_common PRIVATE msgpack-cxx cppzmq)
endif()

add_executable(lamb_analytic app/lamb_analytic_main.cpp)
target_link_libraries(lamb_analytic PRIVATE cosim::common CLI11::CLI11)
