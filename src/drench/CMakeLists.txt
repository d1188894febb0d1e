# The coupling library: geometry kernels, coupling, io. Knows nothing of processes or transports.
file(GLOB DRENCH_CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/geometry/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/coupling/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/surface/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/wetting/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/energy/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/scene/*.cpp)
add_library(drench_core ${DRENCH_CORE_SOURCES})
target_include_directories(drench_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(drench_core PUBLIC Eigen3::Eigen Boost::headers nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX PNG::PNG)

# Transports (shared memory, DDS) live in their own library: the coupling library knows nothing of them.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/transport/CMakeLists.txt)
  add_subdirectory(transport)
endif()
