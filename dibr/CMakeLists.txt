vantage_add_library(NAME dibr
  SRCS
    tv_inpaint.cpp
    edge_weights.cpp
    tgv_inpaint.cpp
    internal/band.cpp
    internal/components.cpp
    internal/dual_repair.cpp
    viewpoint.cpp
    depth_mesh_warp.cpp
    disocclusion.cpp
    pipeline.cpp
  PUBLIC_LIBS vantage::core vantage::raycast
  PRIVATE_LIBS opencv_imgproc TBB::tbb)
# Lets GCC and Clang vectorize sqrt (no errno is ever read) and the selects of the solver's
# loops (no floating-point exception flag is ever read); neither changes a value. Contraction
# to FMA stays off so that every CPU's clone of the kernels (tv_inpaint.cpp) rounds alike.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(vantage_dibr PRIVATE -fno-math-errno -fno-trapping-math
                                              -ffp-contract=off)
endif()
