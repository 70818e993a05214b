cmake_minimum_required(VERSION 3.18)
project(vantage VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17 CACHE STRING "C++ standard (17 or 20)")
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(VANTAGE_WERROR "Treat warnings as errors (CI)" OFF)
option(VANTAGE_BUILD_TESTS "Build the GoogleTest suites" ON)
option(VANTAGE_WITH_OPEN3D "Build the Open3D 0.16 benchmark peer (scripts/bench-fusion.sh)" OFF)
set(VANTAGE_SANITIZE "" CACHE STRING
    "Sanitizers for every target: address,undefined or thread (scripts/test-sanitizers.sh)")

if(VANTAGE_SANITIZE)
  # UBSan findings abort (so CTest sees them); frame pointers keep the reports readable.
  set(vantage_san_flags -fsanitize=${VANTAGE_SANITIZE} -fno-omit-frame-pointer)
  if(VANTAGE_SANITIZE MATCHES "undefined")
    list(APPEND vantage_san_flags -fno-sanitize-recover=undefined)
  endif()
  add_compile_options(${vantage_san_flags})
  add_link_options(-fsanitize=${VANTAGE_SANITIZE})
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(VantageHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(TBB REQUIRED)
# Debian ships FindOpenVDB.cmake outside CMake's default module path.
foreach(dir /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/aarch64-linux-gnu/cmake/OpenVDB
            /usr/lib/cmake/OpenVDB /usr/local/lib/cmake/OpenVDB)
  if(EXISTS ${dir}/FindOpenVDB.cmake)
    list(APPEND CMAKE_MODULE_PATH ${dir})
  endif()
endforeach()
find_package(OpenVDB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# libdeflate (Debian's libdeflate-dev): the PNG decoder's inflate, 2-3x zlib's speed.
find_package(PkgConfig REQUIRED)
pkg_check_modules(libdeflate REQUIRED IMPORTED_TARGET libdeflate)

add_subdirectory(datasets)
add_subdirectory(fusion)
add_subdirectory(raycast)
add_subdirectory(dibr)
add_subdirectory(apps)

if(VANTAGE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
