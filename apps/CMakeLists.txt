# The CLI: command functions in a small static library that tests link, and the binary.
add_library(vantage_cli STATIC
  cli.cpp
  info_command.cpp
  synth_command.cpp
  reconstruct_command.cpp
  eval_command.cpp
  depth_command.cpp
)
target_include_directories(vantage_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(vantage_cli PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(vantage_cli PUBLIC vantage::datasets vantage::fusion vantage::raycast nlohmann_json::nlohmann_json CLI11::CLI11)

add_executable(vantage main.cpp)
target_compile_options(vantage PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(vantage PRIVATE vantage_cli CLI11::CLI11 TBB::tbb)

# Benchmark peers link Open3D, which no other target may see.
if(VANTAGE_WITH_OPEN3D)
  add_subdirectory(bench)
endif()
