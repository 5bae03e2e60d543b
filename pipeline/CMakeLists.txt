# pipeline: the stages run on a capture (camera, inertial, association, fusion, `vipcap run`).
vipcap_add_library(vipcap_pipeline vipcap_synth vipcap_eval vipcap_formats vipcap_mocap vipcap_fusion vipcap_calib
  vipcap_inertial)

# VIPCAP_BUILD_ID = version[+commit[-dirty-hash]] for the stage fingerprints, regenerated at
# every build by pipeline/build_id.cmake (the header only changes when the source tree does).
find_package(Git QUIET)
set(_vipcap_build_id_header "${CMAKE_CURRENT_BINARY_DIR}/generated/pipeline/build_id.h")
add_custom_target(vipcap_build_id
  COMMAND "${CMAKE_COMMAND}" -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${_vipcap_build_id_header}
          -DVERSION=${PROJECT_VERSION} -DGIT=${GIT_EXECUTABLE}
          -DTEMPLATE=${CMAKE_CURRENT_SOURCE_DIR}/build_id.h.in
          -P "${CMAKE_CURRENT_SOURCE_DIR}/build_id.cmake"
  BYPRODUCTS "${_vipcap_build_id_header}"
  COMMENT "vipcap build id"
  VERBATIM)
add_dependencies(vipcap_pipeline vipcap_build_id)
target_include_directories(vipcap_pipeline PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/generated")
