add_executable(drench main.cpp ccd_bench.cpp bench_coupling.cpp)
target_link_libraries(drench PRIVATE drench_core CLI11::CLI11 nlohmann_json::nlohmann_json)
