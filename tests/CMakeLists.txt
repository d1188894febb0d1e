include(GoogleTest)
add_subdirectory(unit)
add_subdirectory(validation)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/integration/CMakeLists.txt)
  add_subdirectory(integration)
endif()

# The build's include check (cmake/check_includes.cmake, run before each folder of src/drench compiles):
# a header that includes a folder outside its module's list is refused naming the line (positive control
# on a fixture), and one that stays inside passes.
add_test(NAME build_refuses_an_include_outside_a_folders_dependencies
  COMMAND ${CMAKE_COMMAND} -DMODULE=geometry -DALLOWED= -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/fixtures/include_outside_module
          -DSTAMP=${CMAKE_CURRENT_BINARY_DIR}/include_check_bad.stamp -P ${PROJECT_SOURCE_DIR}/cmake/check_includes.cmake)
set_tests_properties(build_refuses_an_include_outside_a_folders_dependencies PROPERTIES LABELS unit
  PASS_REGULAR_EXPRESSION "src/drench/geometry/bad.hpp: #include \"drench/surface/reconstruct.hpp\"")
add_test(NAME build_accepts_an_include_inside_a_folders_dependencies
  COMMAND ${CMAKE_COMMAND} -DMODULE=geometry -DALLOWED=surface -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/fixtures/include_outside_module
          -DSTAMP=${CMAKE_CURRENT_BINARY_DIR}/include_check_good.stamp -P ${PROJECT_SOURCE_DIR}/cmake/check_includes.cmake)
set_tests_properties(build_accepts_an_include_inside_a_folders_dependencies PROPERTIES LABELS unit)
