file(GLOB DRENCH_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(drench ${DRENCH_CLI_SOURCES})
target_link_libraries(drench PRIVATE drench_core drench_version CLI11::CLI11 nlohmann_json::nlohmann_json)
# Data (the loopback-only DDS configuration) is found relative to the binary, in the build tree and installed.
# So is libdrench.so, which drench run names to external participants (DRENCH_LIBRARY, for ctypes).
file(RELATIVE_PATH DRENCH_LIB_DIR_FROM_BIN /p/${CMAKE_INSTALL_BINDIR} /p/${CMAKE_INSTALL_LIBDIR})
target_compile_definitions(drench PRIVATE DRENCH_DATA_DIR_FROM_BIN="${DRENCH_DATA_DIR_FROM_BIN}"
                                          DRENCH_LIB_DIR_FROM_BIN="${DRENCH_LIB_DIR_FROM_BIN}")
install(TARGETS drench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
