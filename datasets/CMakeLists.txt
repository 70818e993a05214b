# vantage::core: the header-only data model (types.h, error.h). fusion and later modules link
# only this, never the file-format code.
add_library(vantage_core INTERFACE)
add_library(vantage::core ALIAS vantage_core)
target_include_directories(vantage_core INTERFACE ${PROJECT_SOURCE_DIR})
target_compile_features(vantage_core INTERFACE cxx_std_17)
target_link_libraries(vantage_core INTERFACE Eigen3::Eigen opencv_core)

vantage_add_library(NAME datasets
  SRCS
    image_io.cpp
    trajectory.cpp
    sync.cpp
    sequence.cpp
    sequence_stats.cpp
    readers.cpp
    tum_reader.cpp
    frames_reader.cpp
    redwood_reader.cpp
    replica_reader.cpp
    middlebury_reader.cpp
    internal/parse.cpp
    internal/image_decode.cpp
    internal/png_decode.cpp
    internal/png_encode.cpp
    resample.cpp
    calibration_files.cpp
    synthetic.cpp
    synthetic_writer.cpp
  PUBLIC_LIBS vantage::core
  PRIVATE_LIBS opencv_imgcodecs opencv_imgproc TBB::tbb nlohmann_json::nlohmann_json
    PkgConfig::libdeflate)
