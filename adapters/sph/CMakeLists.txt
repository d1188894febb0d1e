add_executable(drench-sph main.cpp)
target_link_libraries(drench-sph PRIVATE drench_adapter_support drench_sph)
install(TARGETS drench-sph RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
