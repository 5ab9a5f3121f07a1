# Two libraries (the dependency direction is stated in the top-level CMakeLists.txt):
#
# cosim::common (cosim_common): what the solvers and the coupler share that is not transport: configuration
#   parsing and errors with file:line, materials, sources, the partition of unity, the central-difference
#   integrator, logging, HDF5/CSV/XDMF output and checkpoint archives, Lamb's and the line source's analytic
#   solutions, the sparse-operator format of the interface operators. Depends on nothing of this project.
file(GLOB COSIM_COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_common ${COSIM_COMMON_SOURCES})
add_library(cosim::common ALIAS cosim_common)
target_include_directories(cosim_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_common
  PUBLIC cosim::options Eigen3::Eigen tomlplusplus::tomlplusplus
  PRIVATE hdf5::hdf5_cpp hdf5::hdf5 CLI11::CLI11)
# MPI stays behind cosim::Communicator (communicator.hpp): only communicator.cpp includes mpi.h.
if(COSIM_MPI)
  target_link_libraries(cosim_common PRIVATE MPI::MPI_C)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/communicator.cpp PROPERTIES COMPILE_DEFINITIONS "COSIM_HAVE_MPI=1;OMPI_SKIP_MPICXX=1;MPICH_SKIP_MPICXX=1")  # the C API only
endif()

# cosim::runtime (cosim_coupling_runtime, namespace cosim::runtime and its cosim::protocol, cosim::transport): the
#   coupling runtime every participant and the coupler run on: the wire protocol (messages, schema), the
#   transports (ZeroMQ, in-process, CurveZMQ keys), the handshake and session, the [coupling] configuration, and
#   the one time loop of every solver with the participant's side of the exchange and its checkpoints.
#   Depends on cosim::common; cosim::common never includes it.
file(GLOB COSIM_RUNTIME_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/runtime/src/*.cpp)
add_library(cosim_coupling_runtime ${COSIM_RUNTIME_SOURCES})
add_library(cosim::runtime ALIAS cosim_coupling_runtime)
target_include_directories(cosim_coupling_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/runtime/include)
target_link_libraries(cosim_coupling_runtime PUBLIC cosim::common PRIVATE hdf5::hdf5_cpp hdf5::hdf5)
# The wire format and the transports are implementation details: only protocol.cpp and the transport
# sources include msgpack.hpp / zmq.hpp, so both stay PRIVATE (physics code cannot include them).
if(TARGET msgpackc-cxx)
  target_link_libraries(cosim_coupling_runtime PRIVATE msgpackc-cxx cppzmq)
else()
  target_link_libraries(cosim_coupling_runtime PRIVATE msgpack-cxx cppzmq)
endif()

add_executable(lamb_analytic app/lamb_analytic_main.cpp)
target_link_libraries(lamb_analytic PRIVATE cosim::common CLI11::CLI11)

add_executable(layered_analytic app/layered_analytic_main.cpp)
target_link_libraries(layered_analytic PRIVATE cosim::common CLI11::CLI11)
