# Benchmark peers: the same datasets fused by another engine, read through vantage's own readers
# so that every engine sees identical frames. Built only with -DVANTAGE_WITH_OPEN3D=ON.
#
# Debian 12's libopen3d-dev (0.16.1) ships a CMake config (Open3D::Open3D; it pulls in Eigen3 and
# fmt itself). Its version file demands an exact match (0.16.1), so the minor version is checked
# here instead. The package is built without NDEBUG, so Open3D's internal asserts are live.
find_package(Open3D REQUIRED CONFIG)
if(NOT Open3D_VERSION MATCHES "^0\\.16\\.")
  message(FATAL_ERROR "open3d_fusion_peer targets Open3D 0.16 (Debian 12's libopen3d-dev); "
                      "found ${Open3D_VERSION} at ${Open3D_CONFIG}")
endif()

add_executable(open3d_fusion_peer open3d_fusion_peer.cpp)
target_compile_options(open3d_fusion_peer PRIVATE ${VANTAGE_WARNING_FLAGS})
target_link_libraries(open3d_fusion_peer PRIVATE
  vantage::datasets Open3D::Open3D CLI11::CLI11 nlohmann_json::nlohmann_json opencv_imgproc)
