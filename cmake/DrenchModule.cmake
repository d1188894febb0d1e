# One library per folder of src/drench (DESIGN: each folder's README says what it may depend on, and the
# build enforces it):
#   drench_module(NAME [MODULES folders it links] [HEADERS folders whose headers alone it may include]
#                 [LIBS targets it links])
# builds drench_NAME from NAME/*.cpp, linking exactly the modules and targets named, and checks before
# compiling that no file of NAME includes a drench header of a folder outside MODULES and HEADERS
# (check_includes.cmake):
# such an include fails the build naming the file, the line and the folders allowed.
set(DRENCH_CHECK_INCLUDES ${CMAKE_CURRENT_LIST_DIR}/check_includes.cmake)

function(drench_module name)
  cmake_parse_arguments(M "" "" "MODULES;HEADERS;LIBS" ${ARGN})
  set(dir ${CMAKE_CURRENT_SOURCE_DIR}/${name})
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*.cpp)
  file(GLOB headers CONFIGURE_DEPENDS ${dir}/*.hpp)
  set(stamp ${CMAKE_CURRENT_BINARY_DIR}/${name}.includes_checked)
  add_custom_command(
    OUTPUT ${stamp}
    COMMAND ${CMAKE_COMMAND} -DMODULE=${name} "-DALLOWED=${M_MODULES};${M_HEADERS}" -DDIR=${dir} -DSTAMP=${stamp}
            -P ${DRENCH_CHECK_INCLUDES}
    DEPENDS ${sources} ${headers} ${DRENCH_CHECK_INCLUDES}
    COMMENT "Checking that src/drench/${name} includes only ${name} ${M_MODULES} ${M_HEADERS}"
    VERBATIM)
  add_custom_target(drench_${name}_includes DEPENDS ${stamp})
  if(sources)
    add_library(drench_${name} STATIC ${sources})
    set(scope PUBLIC)
  else()
    add_library(drench_${name} INTERFACE)
    set(scope INTERFACE)
  endif()
  add_dependencies(drench_${name} drench_${name}_includes)
  target_include_directories(drench_${name} ${scope} ${PROJECT_SOURCE_DIR}/src)
  foreach(m ${M_MODULES})
    target_link_libraries(drench_${name} ${scope} drench_${m})
  endforeach()
  if(M_LIBS)
    target_link_libraries(drench_${name} ${scope} ${M_LIBS})
  endif()
endfunction()
