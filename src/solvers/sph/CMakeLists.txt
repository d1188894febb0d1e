# Reference SPH fluid solver (DFSPH or PCISPH): a plain library (Eigen, OpenMP, the standard library; nothing of src/drench).
add_library(drench_sph cell_grid.cpp solver.cpp pressure_DFSPH_Bender2015.cpp
            pressure_PCISPH_Solenthaler2009.cpp viscosity_Morris1997.cpp xsph_Monaghan1989.cpp)
target_include_directories(drench_sph PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(drench_sph PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)

add_executable(drench-bench-sph ${PROJECT_SOURCE_DIR}/bench/sph_bench.cpp)
target_link_libraries(drench-bench-sph PRIVATE drench_sph)
