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
    DRENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DRENCH_DDS_LOOPBACK_CONFIG="${PROJECT_SOURCE_DIR}/examples/cyclonedds-loopback.xml")
  add_dependencies(${name} drench-test-participant drench-coupler drench-solverdummy-cpp drench-solverdummy-c)
  # Fault tests are named Fault*/...; everything else here is `integration`.
  gtest_discover_tests(${name} TEST_FILTER "-*Fault*" TEST_LIST ${name}_integration PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
  gtest_discover_tests(${name} TEST_FILTER "*Fault*" TEST_LIST ${name}_fault PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
  file(APPEND ${DRENCH_FAULT_LABELS}
       "if(${name}_fault)\n  set_tests_properties(\${${name}_fault} PROPERTIES LABELS \"integration;fault\")\nendif()\n")
endforeach()
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${DRENCH_FAULT_LABELS})

# The installed package (test_install.cpp): cmake --install into a temporary prefix, out-of-tree consumers
# built with this build's tools, and the symbols libdrench.so exports.
find_program(DRENCH_PKG_CONFIG_EXECUTABLE pkg-config)
if(NOT DRENCH_PKG_CONFIG_EXECUTABLE)
  set(DRENCH_PKG_CONFIG_EXECUTABLE "")
endif()
target_link_libraries(test_install PRIVATE drench_version)
target_link_libraries(test_runtime PRIVATE drench_version)
target_compile_definitions(test_install PRIVATE
  DRENCH_BUILD_DIR="${CMAKE_BINARY_DIR}"
  DRENCH_CMAKE="${CMAKE_COMMAND}"
  DRENCH_CMAKE_GENERATOR="${CMAKE_GENERATOR}"
  DRENCH_MAKE_PROGRAM="${CMAKE_MAKE_PROGRAM}"
  DRENCH_C_COMPILER="${CMAKE_C_COMPILER}"
  DRENCH_CXX_COMPILER="${CMAKE_CXX_COMPILER}"
  DRENCH_PKG_CONFIG="${DRENCH_PKG_CONFIG_EXECUTABLE}"
  DRENCH_NM="${CMAKE_NM}"
  DRENCH_OBJDUMP="${CMAKE_OBJDUMP}"
  DRENCH_LIBRARY="$<TARGET_FILE:drench_participant>")
# cmake --install needs everything it installs built.
add_dependencies(test_install drench drench-coupler drench-sph drench-cloth drench-mesh drench_participant)

# Every DDS test again, inside a network namespace that has only the loopback interface.
add_test(NAME dds_tests_in_a_loopback_only_network_namespace
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_loopback_namespace.sh $<TARGET_FILE:test_runtime> --gtest_filter=*/1)
add_test(NAME dds_link_tests_in_a_loopback_only_network_namespace
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_loopback_namespace.sh $<TARGET_FILE:test_dds_link>)
set_tests_properties(dds_tests_in_a_loopback_only_network_namespace dds_link_tests_in_a_loopback_only_network_namespace
  PROPERTIES LABELS "integration;fault" SKIP_RETURN_CODE 77 TIMEOUT 300)

# A DDS session across three network namespaces (coupler, fluid, cloth) on a private veth subnet: the same
# frames as on loopback, and a cut link ends the run within the liveliness lease (multihost_dds.sh).
add_test(NAME dds_session_across_three_network_namespaces
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/multihost_dds.sh ${CMAKE_BINARY_DIR}/bin ${PROJECT_SOURCE_DIR})
set_tests_properties(dds_session_across_three_network_namespaces
  PROPERTIES LABELS "integration;fault" SKIP_RETURN_CODE 77 TIMEOUT 180)

# External participants and the Python module (test_external.cpp): Debian's python3 with python3-numpy (the
# tests skip, saying so, where numpy is missing), drench run and the reference mesh adapter.
set(DRENCH_PYTHON /usr/bin/python3 CACHE FILEPATH "The Python (with numpy) the Python tests run")
target_compile_definitions(test_external PRIVATE DRENCH_PYTHON="${DRENCH_PYTHON}"
  DRENCH_LIBRARY="$<TARGET_FILE:drench_participant>")
add_dependencies(test_external drench drench-mesh drench_participant)

# The C ABI's limits (drench_state) are tested through the library itself.
target_link_libraries(test_fault_limits PRIVATE drench_participant)

# bench/lib.sh (bench_notes.sh): the benchmarks rewrite their results files' tables and keep the "## Notes"
# section below them.
add_test(NAME bench_results_keep_their_notes
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench_notes.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(bench_results_keep_their_notes PROPERTIES LABELS unit TIMEOUT 30)
