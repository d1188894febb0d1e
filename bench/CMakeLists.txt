# Benchmarks that report speed together with error; never run by ctest (see README.md).
add_executable(drench-bench-transport transport_bench.cpp)
target_link_libraries(drench-bench-transport PRIVATE drench_transport drench_core)
# Build-tree only (never installed): the source tree's loopback-only DDS configuration.
target_compile_definitions(drench-bench-transport PRIVATE
  DRENCH_DDS_LOOPBACK_CONFIG="${PROJECT_SOURCE_DIR}/examples/cyclonedds-loopback.xml")
