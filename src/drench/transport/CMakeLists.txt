# Transports: shared memory (Boost.Interprocess) and DDS (Cyclone DDS C API, types from idl/).
# Knows the protocol, not SPH or cloth; the coupling library does not know this one.
find_package(Threads REQUIRED)
# DRENCH_WITH_DDS=OFF (library-only builds): dds_link_off.cpp refuses dds:// URIs instead.
if(DRENCH_WITH_DDS)
  add_library(drench_transport protocol.cpp link.cpp shm_link.cpp dds_link.cpp)
else()
  add_library(drench_transport protocol.cpp link.cpp shm_link.cpp dds_link_off.cpp)
endif()
target_include_directories(drench_transport PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(drench_transport PUBLIC Boost::headers PRIVATE Threads::Threads rt drench_version)
set_target_properties(drench_transport PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(DRENCH_WITH_DDS)
  idlc_generate(TARGET drench_idl FILES ${PROJECT_SOURCE_DIR}/idl/drench.idl)
  target_link_libraries(drench_transport PRIVATE drench_idl CycloneDDS::ddsc)
endif()
