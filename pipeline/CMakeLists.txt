# pipeline: the stages run on a capture (camera, inertial, association, fusion, `vipcap run`).
vipcap_add_library(vipcap_pipeline vipcap_datasets vipcap_fusion vipcap_inertial)

# VIPCAP_BUILD_ID = version[+commit[-dirty]], for the stage fingerprints (pipeline/build_id.h.in).
set(VIPCAP_BUILD_ID "${PROJECT_VERSION}")
find_package(Git QUIET)
if(GIT_FOUND AND EXISTS "${PROJECT_SOURCE_DIR}/.git")
  execute_process(COMMAND "${GIT_EXECUTABLE}" -C "${PROJECT_SOURCE_DIR}" rev-parse --short=12 HEAD
                  OUTPUT_VARIABLE _vipcap_commit OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE _vipcap_git_rc ERROR_QUIET)
  execute_process(COMMAND "${GIT_EXECUTABLE}" -C "${PROJECT_SOURCE_DIR}" status --porcelain
                          --untracked-files=no
                  OUTPUT_VARIABLE _vipcap_dirty OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_vipcap_git_rc EQUAL 0 AND _vipcap_commit)
    set(VIPCAP_BUILD_ID "${VIPCAP_BUILD_ID}+${_vipcap_commit}")
    if(_vipcap_dirty)
      set(VIPCAP_BUILD_ID "${VIPCAP_BUILD_ID}-dirty")
    endif()
  endif()
endif()
configure_file(build_id.h.in "${CMAKE_CURRENT_BINARY_DIR}/generated/pipeline/build_id.h" @ONLY)
target_include_directories(vipcap_pipeline PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/generated")
