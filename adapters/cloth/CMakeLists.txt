add_executable(drench-cloth main.cpp)
target_link_libraries(drench-cloth PRIVATE drench_adapter_support drench_cloth)
install(TARGETS drench-cloth RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
