include(GoogleTest)
set(VANTAGE_SHARED_DATASETS "${PROJECT_SOURCE_DIR}/../shared/datasets" CACHE PATH
    "Real RGB-D datasets for the realdata tests")

vantage_add_test(NAME datasets_test
  SRCS
    datasets/types_test.cpp
    datasets/trajectory_test.cpp
    datasets/sync_test.cpp
    datasets/parse_test.cpp
    datasets/image_io_test.cpp
    datasets/atomic_file_test.cpp
    datasets/reader_errors_test.cpp
    datasets/parser_hardening_test.cpp
    datasets/synthetic_test.cpp
    datasets/png_decode_test.cpp
    datasets/png_encode_test.cpp
  LIBS vantage::datasets TBB::tbb opencv_imgcodecs PkgConfig::libdeflate)

vantage_add_test(NAME datasets_realdata_test
  SRCS datasets/realdata_test.cpp
  LIBS vantage::datasets opencv_imgcodecs
  LABELS realdata)

vantage_add_test(NAME fusion_test
  SRCS
    fusion/tsdf_volume_test.cpp
    fusion/ply_io_test.cpp
    fusion/mesh_eval_test.cpp
  LIBS vantage::fusion vantage::datasets TBB::tbb)

vantage_add_test(NAME apps_test
  SRCS apps/cli_test.cpp apps/output_safety_test.cpp apps/config_test.cpp apps/demo_test.cpp
    apps/report_test.cpp apps/depth_index_test.cpp apps/bench_test.cpp
  LIBS vantage_cli)
find_program(VANTAGE_CHROMIUM NAMES chromium chromium-browser)
target_compile_definitions(apps_test PRIVATE VANTAGE_BINARY="$<TARGET_FILE:vantage>"
  VANTAGE_CHROMIUM="${VANTAGE_CHROMIUM}")
add_dependencies(apps_test vantage)

vantage_add_test(NAME stream_test
  SRCS apps/stream_test.cpp
  LIBS vantage_cli opencv_imgcodecs opencv_core
  LABELS stream)

vantage_add_test(NAME apps_realdata_test
  SRCS apps/reconstruct_realdata_test.cpp apps/demo_realdata_test.cpp
  LIBS vantage_cli
  LABELS realdata)

vantage_add_test(NAME raycast_test
  SRCS
    raycast/tsdf_raycaster_test.cpp
    raycast/mesh_renderer_test.cpp
    raycast/depth_protocols_test.cpp
  LIBS vantage::raycast vantage::fusion vantage::datasets TBB::tbb)

vantage_add_test(NAME dibr_test
  SRCS
    dibr/tv_inpaint_test.cpp
    dibr/components_test.cpp
    dibr/tgv_inpaint_test.cpp
    dibr/edge_weights_test.cpp
  LIBS vantage::dibr TBB::tbb opencv_imgproc
  LABELS dibr)

vantage_add_test(NAME dibr_realdata_test
  SRCS dibr/restore_realdata_test.cpp
  LIBS vantage_cli vantage::dibr opencv_photo opencv_imgproc
  LABELS realdata)

vantage_add_test(NAME dibr_view_test
  SRCS dibr/view_synthesis_test.cpp dibr/dibr_command_test.cpp
  LIBS vantage_cli vantage::dibr TBB::tbb opencv_imgproc
  LABELS dibr)

vantage_add_test(NAME raycast_realdata_test
  SRCS raycast/depth_protocols_realdata_test.cpp
  LIBS vantage::raycast vantage::datasets
  LABELS realdata)

add_subdirectory(fuzz)

# Numerical stress suite across modules (hostile inputs, each with a defined outcome).
vantage_add_test(NAME stress_test
  SRCS stress/stress_test.cpp
  LIBS vantage::dibr vantage::raycast vantage::fusion vantage::datasets TBB::tbb
  LABELS stress)
