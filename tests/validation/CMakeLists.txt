# Validation tests (label `validation`): solvers and reconstruction against analytic answers and external
# data. One GoogleTest executable per test_*.cpp; test_sph_* link the SPH solver, test_cloth_* the cloth
# solver, everything links drench_core.
file(GLOB DRENCH_VALIDATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${DRENCH_VALIDATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE drench_core GTest::gtest_main)
  if(name MATCHES "^test_sph_")
    target_link_libraries(${name} PRIVATE drench_sph)
  elseif(name MATCHES "^test_cloth_")
    target_link_libraries(${name} PRIVATE drench_cloth)
  endif()
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit)
  if(name MATCHES "^test_(energy|cloth_coupling)_")  # end to end through drench run (drench_run.hpp)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
    add_dependencies(${name} drench drench-coupler drench-sph drench-cloth drench-mesh)
  endif()
  target_compile_definitions(${name} PRIVATE
    DRENCH_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
    DRENCH_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    DRENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS validation DISCOVERY_TIMEOUT 60)
endforeach()
