cmake_minimum_required(VERSION 3.25)
project(drench VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# Install layout (cmake --install BUILD --prefix P): P/bin, P/lib (libdrench.so, cmake/drench, pkgconfig),
# P/include/drench, P/share/drench (the DDS configurations and examples/). Installed binaries find
# libdrench.so and the data relative to their own location, so a prefix can be moved as a whole. The build
# tree has the same shape: build/bin next to build/share/drench.
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
file(RELATIVE_PATH DRENCH_DATA_DIR_FROM_BIN /p/${CMAKE_INSTALL_BINDIR} /p/${CMAKE_INSTALL_DATADIR}/drench)
configure_file(examples/cyclonedds-loopback.xml
               ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/${DRENCH_DATA_DIR_FROM_BIN}/cyclonedds-loopback.xml COPYONLY)
install(FILES examples/cyclonedds-loopback.xml examples/cyclonedds-multihost.xml.in DESTINATION ${CMAKE_INSTALL_DATADIR}/drench COMPONENT runtime)
install(DIRECTORY examples/ DESTINATION ${CMAKE_INSTALL_DATADIR}/drench/examples COMPONENT runtime
        PATTERN CMakeLists.txt EXCLUDE)
# The Python module next to the examples (examples/external_python.json starts {scene_dir}/../python/...).
install(FILES python/drench.py python/solverdummy.py DESTINATION ${CMAKE_INSTALL_DATADIR}/drench/python
        COMPONENT runtime)

option(DRENCH_WERROR "Treat warnings as errors" OFF)
option(DRENCH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(DRENCH_WERROR)
  add_compile_options(-Werror)
endif()
if(DRENCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# For a solver that only joins sessions: libdrench (the adapter API and the transports) and nothing else, no
# Eigen, CLI11, OpenMP, libpng, solvers, tools or tests; with DRENCH_WITH_DDS=OFF also without Cyclone DDS
# (dds:// URIs are then refused, naming this option). The coupler and the tools need the full build.
option(DRENCH_LIBRARY_ONLY "Build only libdrench, the adapter API" OFF)
option(DRENCH_WITH_DDS "Build the dds:// transport (Cyclone DDS)" ON)
if(NOT DRENCH_WITH_DDS AND NOT DRENCH_LIBRARY_ONLY)
  message(FATAL_ERROR "DRENCH_WITH_DDS=OFF needs DRENCH_LIBRARY_ONLY=ON: drench-coupler and the tools speak dds://")
endif()

find_package(Boost 1.74 REQUIRED)
if(DRENCH_WITH_DDS)
  find_package(CycloneDDS REQUIRED)
endif()
if(DRENCH_LIBRARY_ONLY)
  add_subdirectory(src/drench/transport)
  add_subdirectory(adapters/api)
  return()
endif()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenMP REQUIRED)
find_package(PNG REQUIRED)

add_subdirectory(src/drench)
add_subdirectory(src/solvers)
add_subdirectory(adapters)
add_subdirectory(coupler_daemon)
add_subdirectory(bench)
add_subdirectory(tools/drench)
if(EXISTS ${PROJECT_SOURCE_DIR}/examples/CMakeLists.txt)
  add_subdirectory(examples)
endif()

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
