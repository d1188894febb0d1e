# drench-coupler: the coupling daemon. Owns a session, runs windows in lockstep over a transport.
add_executable(drench-coupler main.cpp daemon.cpp implicit.cpp wetting_stage.cpp)
target_link_libraries(drench-coupler PRIVATE drench_core drench_transport drench_version CLI11::CLI11 nlohmann_json::nlohmann_json)
install(TARGETS drench-coupler RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
