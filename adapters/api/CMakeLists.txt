# The adapter API: one C++ header (drench/participant.hpp) and a C ABI (drench/drench.h), as the shared
# library libdrench.so that solvers link (C, C++, Fortran via bind(C), Python via ctypes). Installed with
# drenchConfig.cmake (target drench::drench) and drench.pc; it exports the API and nothing else.
configure_file(version.h.in ${PROJECT_BINARY_DIR}/include/drench/version.h @ONLY)
# The version macros alone, for the binaries' --version.
add_library(drench_version INTERFACE)
target_include_directories(drench_version INTERFACE ${PROJECT_BINARY_DIR}/include)

add_library(drench_participant SHARED participant.cpp drench_c.cpp)
add_library(drench::drench ALIAS drench_participant)
set_target_properties(drench_participant PROPERTIES
  OUTPUT_NAME drench EXPORT_NAME drench VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/libdrench.map)
target_include_directories(drench_participant PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(drench_participant PRIVATE drench_transport)
# The static transport library and what it instantiates stay inside: only the API is exported.
target_link_options(drench_participant PRIVATE -Wl,--exclude-libs,ALL
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/libdrench.map)

install(TARGETS drench_participant EXPORT drenchTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime NAMELINK_COMPONENT development)
install(FILES include/drench/participant.hpp include/drench/drench.h include/drench/span.hpp
              include/drench/export.h ${PROJECT_BINARY_DIR}/include/drench/version.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/drench COMPONENT development)

# find_package(drench CONFIG): drenchConfig.cmake, its version file and the exported target drench::drench.
include(CMakePackageConfigHelpers)
set(DRENCH_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/drench)
install(EXPORT drenchTargets NAMESPACE drench:: DESTINATION ${DRENCH_CMAKE_DIR} COMPONENT development)
configure_package_config_file(drenchConfig.cmake.in ${PROJECT_BINARY_DIR}/drenchConfig.cmake
  INSTALL_DESTINATION ${DRENCH_CMAKE_DIR} PATH_VARS CMAKE_INSTALL_BINDIR CMAKE_INSTALL_DATADIR)
# 0.x: a minor version may change the API, so only the same major.minor is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/drenchConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/drenchConfig.cmake ${PROJECT_BINARY_DIR}/drenchConfigVersion.cmake
        DESTINATION ${DRENCH_CMAKE_DIR} COMPONENT development)

# pkg-config: drench.pc, with paths relative to the .pc file, so a prefix moved as a whole still works.
file(RELATIVE_PATH DRENCH_PC_TO_PREFIX /p/${CMAKE_INSTALL_LIBDIR}/pkgconfig /p)
string(REGEX REPLACE "/$" "" DRENCH_PC_TO_PREFIX "${DRENCH_PC_TO_PREFIX}")
configure_file(drench.pc.in ${PROJECT_BINARY_DIR}/drench.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/drench.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
        COMPONENT development)
