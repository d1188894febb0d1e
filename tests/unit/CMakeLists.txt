# One GoogleTest executable per test_*.cpp, label `unit`. Tests that read ../shared/data get its path
# through DRENCH_SHARED_DATA and skip with a message when the folder is absent.
file(GLOB DRENCH_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${DRENCH_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE drench_core GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    DRENCH_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
    DRENCH_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  gtest_discover_tests(${name} PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endforeach()
