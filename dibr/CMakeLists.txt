vantage_add_library(NAME dibr
  SRCS
    tv_inpaint.cpp
    edge_weights.cpp
    tgv_inpaint.cpp
    internal/band.cpp
    internal/components.cpp
    viewpoint.cpp
    depth_mesh_warp.cpp
    disocclusion.cpp
    pipeline.cpp
  PUBLIC_LIBS vantage::core vantage::raycast
  PRIVATE_LIBS opencv_imgproc TBB::tbb)
# Lets GCC and Clang vectorize sqrt in the solver's loops (no errno is ever read).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(vantage_dibr PRIVATE -fno-math-errno)
endif()
