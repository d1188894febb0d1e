# The coupling library, one static library per folder with the dependencies its README states
# (cmake/DrenchModule.cmake: an include of another folder fails the build). Knows nothing of processes or
# transports, except the scene module's use of the transport's limits (a header).
include(${PROJECT_SOURCE_DIR}/cmake/DrenchModule.cmake)

# Transports (shared memory, DDS) live in their own library: the coupling library knows nothing of them.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/transport/CMakeLists.txt)
  add_subdirectory(transport)
endif()
# The header-only part of the transport the scene module may read (limits.hpp: slots per session).
add_library(drench_transport_limits INTERFACE)
target_include_directories(drench_transport_limits INTERFACE ${PROJECT_SOURCE_DIR}/src)

drench_module(geometry LIBS Eigen3::Eigen Boost::headers)
drench_module(io MODULES geometry LIBS PNG::PNG nlohmann_json::nlohmann_json)
drench_module(coupling MODULES geometry LIBS nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
drench_module(energy MODULES geometry LIBS nlohmann_json::nlohmann_json)
drench_module(surface MODULES geometry io LIBS OpenMP::OpenMP_CXX)
drench_module(wetting MODULES coupling geometry)
drench_module(scene MODULES coupling geometry io HEADERS transport LIBS drench_transport_limits nlohmann_json::nlohmann_json)

# Everything above, for the tools, adapters and tests that use several folders.
add_library(drench_core INTERFACE)
target_link_libraries(drench_core INTERFACE drench_geometry drench_io drench_coupling drench_energy
                      drench_surface drench_wetting drench_scene)
