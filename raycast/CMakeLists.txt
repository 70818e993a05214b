# OSMesa: Mesa's off-screen software GL (libOSMesa also exports the GL entry points).
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)
find_library(OSMESA_LIBRARY OSMesa REQUIRED)

vantage_add_library(NAME raycast
  SRCS
    tsdf_raycaster.cpp
    mesh_renderer.cpp
    depth_protocols.cpp
  PUBLIC_LIBS vantage::fusion vantage::datasets
  PRIVATE_LIBS TBB::tbb ${OSMESA_LIBRARY} opencv_imgproc)
target_include_directories(vantage_raycast PRIVATE ${OSMESA_INCLUDE_DIR})
