# One GoogleTest executable per module: tests/<module>/*_test.cc -> vipcap_<module>_tests
# (datasets/<lib> -> vipcap_datasets_<lib>_tests).
# Tests that need ../shared/data find it through VIPCAP_SHARED_DATA (set here to the sibling
# folder when it exists) and skip with a message when it is absent.
include(GoogleTest)

get_filename_component(_shared_default "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
set(VIPCAP_SHARED_DATA "${_shared_default}" CACHE PATH "Real data folder (../shared/data)")

function(vipcap_add_tests module)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc)
  if(NOT srcs)
    return()
  endif()
  string(REPLACE "/" "_" target_stem ${module})
  set(target vipcap_${target_stem}_tests)
  add_executable(${target} ${srcs} ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cc)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE ${ARGN} Ceres::ceres GTest::gtest GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    VIPCAP_SHARED_DATA_DEFAULT="${VIPCAP_SHARED_DATA}"
    VIPCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(module STREQUAL "apps")  # the CLI tests run the built binary
    add_dependencies(${target} vipcap)
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "VIPCAP_BINARY=$<TARGET_FILE:vipcap>")
  else()
    gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60)
  endif()
endfunction()

vipcap_add_tests(core vipcap_core)
vipcap_add_tests(body vipcap_body)
vipcap_add_tests(inertial vipcap_inertial)
vipcap_add_tests(vision vipcap_vision)
vipcap_add_tests(calib vipcap_calib)
vipcap_add_tests(fusion vipcap_fusion)
vipcap_add_tests(datasets/mocap vipcap_mocap)
vipcap_add_tests(datasets/formats vipcap_formats)
vipcap_add_tests(datasets/eval vipcap_eval)
vipcap_add_tests(datasets/synth vipcap_synth)
vipcap_add_tests(pipeline vipcap_pipeline)
vipcap_add_tests(apps vipcap_pipeline)
