# Run at build time (cmake -P, target vipcap_build_id): writes OUT, the header defining
# VIPCAP_BUILD_ID = VERSION[+commit[-dirty-HASH]], only when its text changes. HASH is a SHA1 over
# `git diff HEAD` and the untracked files' contents, so every distinct source tree — committed
# or not — is another build for the stage fingerprints of `vipcap run`.
# Inputs: SRC (source dir), OUT, VERSION, GIT (git executable, may be empty), TEMPLATE.
set(id "${VERSION}")
if(GIT AND EXISTS "${SRC}/.git")
  execute_process(COMMAND "${GIT}" -C "${SRC}" rev-parse --short=12 HEAD
                  OUTPUT_VARIABLE commit OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE rc ERROR_QUIET)
  if(rc EQUAL 0 AND commit)
    set(id "${id}+${commit}")
    execute_process(COMMAND "${GIT}" -C "${SRC}" diff HEAD --no-ext-diff
                    OUTPUT_VARIABLE diff ERROR_QUIET)
    execute_process(COMMAND "${GIT}" -C "${SRC}" ls-files --others --exclude-standard
                    OUTPUT_VARIABLE untracked OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    if(diff OR untracked)
      set(text "${diff}")
      if(untracked)
        string(REPLACE "\n" ";" files "${untracked}")
        foreach(f IN LISTS files)
          if(EXISTS "${SRC}/${f}" AND NOT IS_DIRECTORY "${SRC}/${f}")
            file(SHA1 "${SRC}/${f}" h)
            string(APPEND text "\n${f} ${h}")
          endif()
        endforeach()
      endif()
      string(SHA1 hash "${text}")
      string(SUBSTRING "${hash}" 0 12 hash)
      set(id "${id}-dirty-${hash}")
    endif()
  endif()
endif()
set(VIPCAP_BUILD_ID "${id}")
configure_file("${TEMPLATE}" "${OUT}.tmp" @ONLY)
execute_process(COMMAND "${CMAKE_COMMAND}" -E copy_if_different "${OUT}.tmp" "${OUT}")
file(REMOVE "${OUT}.tmp")
