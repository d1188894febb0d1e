add_executable(drench-mesh main.cpp)
target_link_libraries(drench-mesh PRIVATE drench_adapter_support)
install(TARGETS drench-mesh RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
