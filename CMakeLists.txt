# vipcap — video + inertial human pose capture.
# One library target per layer, each linking only the layers below it (docs/ARCHITECTURE.md):
#   core -> body -> {inertial, vision} -> calib -> fusion
#        -> datasets (mocap -> formats -> eval -> synth) -> pipeline -> apps
# Only vision/, calib/ and datasets/ may use OpenCV, OpenGV and AprilTag.
cmake_minimum_required(VERSION 3.18)
project(vipcap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VIPCAP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VIPCAP_BUILD_BENCHMARKS "Build the Google Benchmark executables" ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
# libzip through pkg-config: Debian's libzip CMake config also demands the zipcmp/zipmerge/
# ziptool binaries, which live in separate packages we do not need.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# vipcap_add_library(NAME DEPS...): a layer library from every .cc in the current folder.
# Sources are globbed per folder so that a module's files are exactly what its folder holds.
function(vipcap_add_library name)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  if(srcs)
    add_library(${name} ${srcs})
    target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
    target_link_libraries(${name} PUBLIC ${ARGN})
  else()  # a layer that has only headers so far
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE ${PROJECT_SOURCE_DIR})
    target_link_libraries(${name} INTERFACE ${ARGN})
  endif()
endfunction()

add_subdirectory(core)
add_subdirectory(body)
add_subdirectory(inertial)
# Used only by vision/, calib/ and datasets/ (image synthesis).
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs videoio calib3d)
find_package(apriltag 3.3 REQUIRED)
find_package(opengv REQUIRED)
add_subdirectory(vision)
add_subdirectory(calib)
add_subdirectory(fusion)
add_subdirectory(datasets)
add_subdirectory(pipeline)
add_subdirectory(apps)

if(VIPCAP_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(VIPCAP_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
