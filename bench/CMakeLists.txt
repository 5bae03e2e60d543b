# Google Benchmark executables: bench/<name>_bench.cc -> vipcap_bench_<name>.
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(src ${bench_srcs})
  get_filename_component(stem ${src} NAME_WE)
  string(REGEX REPLACE "_bench$" "" name ${stem})
  add_executable(vipcap_bench_${name} ${src})
  target_link_libraries(vipcap_bench_${name} PRIVATE vipcap_synth vipcap_eval Ceres::ceres
                        benchmark::benchmark benchmark::benchmark_main)
endforeach()
