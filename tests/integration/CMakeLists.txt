# Integration and fault tests (labels `integration`, `fault`): real drench-coupler and participant
# processes over shared memory and DDS (loopback-only configuration), each test under a watchdog.
# One GoogleTest executable per test_*.cpp; binaries they start are in DRENCH_BIN_DIR.
find_package(Threads REQUIRED)
add_executable(drench-test-participant scripted_participant.cpp)
target_link_libraries(drench-test-participant PRIVATE drench_transport drench_core)
file(GLOB DRENCH_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
# gtest_discover_tests splits a LABELS list ("integration;fault" becomes a label and a property named
# "fault"), so the Fault tests get their labels from a file ctest reads after the discovered ones: each
# discovery leaves its test names in the variable named by TEST_LIST.
set(DRENCH_FAULT_LABELS ${CMAKE_CURRENT_BINARY_DIR}/fault_labels.cmake)
file(WRITE ${DRENCH_FAULT_LABELS} "")
foreach(src ${DRENCH_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE drench_transport drench_core GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    DRENCH_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    DRENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(${name} drench-test-participant drench-coupler drench-solverdummy-cpp drench-solverdummy-c)
  # Fault tests are named Fault*/...; everything else here is `integration`.
  gtest_discover_tests(${name} TEST_FILTER "-*Fault*" TEST_LIST ${name}_integration PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(${name} TEST_FILTER "*Fault*" TEST_LIST ${name}_fault PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
  file(APPEND ${DRENCH_FAULT_LABELS}
       "if(${name}_fault)\n  set_tests_properties(\${${name}_fault} PROPERTIES LABELS \"integration;fault\")\nendif()\n")
endforeach()
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${DRENCH_FAULT_LABELS})

# Every DDS test again, inside a network namespace that has only the loopback interface.
add_test(NAME dds_tests_in_a_loopback_only_network_namespace
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_loopback_namespace.sh $<TARGET_FILE:test_runtime> --gtest_filter=*/1)
add_test(NAME dds_link_tests_in_a_loopback_only_network_namespace
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_loopback_namespace.sh $<TARGET_FILE:test_dds_link>)
set_tests_properties(dds_tests_in_a_loopback_only_network_namespace dds_link_tests_in_a_loopback_only_network_namespace
  PROPERTIES LABELS "integration;fault" SKIP_RETURN_CODE 77 TIMEOUT 300)
