# The CLI: command functions in a small static library that tests link, and the binary.
add_library(vantage_cli STATIC
  cli.cpp
  info_command.cpp
  synth_command.cpp
  reconstruct_command.cpp
  eval_command.cpp
  depth_command.cpp
  bench_raycast_command.cpp
  restore_command.cpp
  bench_restore_command.cpp
)
target_include_directories(vantage_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(vantage_cli PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(vantage_cli PUBLIC vantage::datasets vantage::fusion vantage::raycast vantage::dibr nlohmann_json::nlohmann_json CLI11::CLI11)
# bench restore's peers: cv::inpaint and the ximgproc fast global smoother (libopencv-contrib-dev).
target_link_libraries(vantage_cli PRIVATE opencv_photo opencv_ximgproc TBB::tbb)

add_executable(vantage main.cpp)
target_compile_options(vantage PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(vantage PRIVATE vantage_cli CLI11::CLI11 TBB::tbb)

# Benchmark peers link Open3D, which no other target may see.
if(VANTAGE_WITH_OPEN3D)
  add_subdirectory(bench)
endif()
