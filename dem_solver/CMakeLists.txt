# cosim::dem: 2-D discrete-element (Delaplace-type bonded-particle) elastodynamics with brittle link failure:
# triangular-lattice and random Voronoi packings, link kernels, calibration, central-difference driver.
find_package(CGAL REQUIRED)  # CGAL 5.5 is header-only: Delaunay_triangulation_2 for neighbours and point location

file(GLOB COSIM_DEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(cosim_dem ${COSIM_DEM_SOURCES})
add_library(cosim::dem ALIAS cosim_dem)
target_include_directories(cosim_dem PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cosim_dem PUBLIC cosim::runtime PRIVATE CGAL::CGAL hdf5::hdf5_cpp hdf5::hdf5)

add_executable(dem_solver app/dem_solver_main.cpp)
target_link_libraries(dem_solver PRIVATE cosim::dem)

add_executable(dem_calibrate app/dem_calibrate_main.cpp)
target_link_libraries(dem_calibrate PRIVATE cosim::dem CLI11::CLI11)

add_executable(dem_bench bench/dem_bench.cpp)
target_link_libraries(dem_bench PRIVATE cosim::dem CLI11::CLI11)
