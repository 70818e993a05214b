# The CLI: command functions in a small static library that tests link, and the binary.
add_library(vantage_cli STATIC
  cli.cpp
  info_command.cpp
  synth_command.cpp
  reconstruct_command.cpp
  eval_command.cpp
  depth_command.cpp
  bench_raycast_command.cpp
  bench_fusion_command.cpp
  process.cpp
  report_command.cpp
  restore_command.cpp
  bench_restore_command.cpp
  dibr_command.cpp
  bench_dibr_command.cpp
  bench_decode_command.cpp
  view_options.cpp
  stream_pipeline.cpp
  stream_command.cpp
  demo_command.cpp
)
target_include_directories(vantage_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(vantage_cli PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(vantage_cli PUBLIC vantage::datasets vantage::fusion vantage::raycast vantage::dibr nlohmann_json::nlohmann_json CLI11::CLI11)
# bench restore's peers: cv::inpaint and the ximgproc fast global smoother (libopencv-contrib-dev).
target_link_libraries(vantage_cli PRIVATE opencv_photo opencv_ximgproc TBB::tbb)

# Machine context for reports: the revision and build type this binary was built from.
execute_process(COMMAND git -C ${PROJECT_SOURCE_DIR} describe --always --dirty
                OUTPUT_VARIABLE VANTAGE_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT VANTAGE_GIT_REVISION)
  set(VANTAGE_GIT_REVISION unknown)
endif()
set_source_files_properties(cli.cpp PROPERTIES COMPILE_DEFINITIONS
  "VANTAGE_GIT_REVISION=\"${VANTAGE_GIT_REVISION}\";VANTAGE_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\"")

add_executable(vantage main.cpp)
target_compile_options(vantage PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(vantage PRIVATE vantage_cli CLI11::CLI11 TBB::tbb)

# Benchmark peers link Open3D, which no other target may see.
if(VANTAGE_WITH_OPEN3D)
  add_subdirectory(bench)
endif()
