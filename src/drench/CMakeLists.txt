add_library(drench_core
  geometry/point_triangle_distance.cpp
  geometry/point_triangle_ccd.cpp
  io/ccd_queries.cpp
)
target_include_directories(drench_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(drench_core PUBLIC Eigen3::Eigen Boost::headers)
