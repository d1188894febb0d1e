# The two "solver dummies": minimal participants that a third party can copy (C++ and C).
add_executable(drench-solverdummy-cpp solverdummy.cpp)
target_link_libraries(drench-solverdummy-cpp PRIVATE drench_participant)
add_executable(drench-solverdummy-c solverdummy.c)
target_link_libraries(drench-solverdummy-c PRIVATE drench_participant)
target_compile_options(drench-solverdummy-c PRIVATE -std=c11)
install(TARGETS drench-solverdummy-cpp drench-solverdummy-c RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
