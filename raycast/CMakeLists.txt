# OSMesa: Mesa's off-screen software GL (libOSMesa also exports the GL entry points). It is
# opened at run time by the mesh renderer (dlopen), not linked: the headers are needed here, the
# library's path is the fallback when its soname is not found.
find_path(OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
get_filename_component(OSMESA_LIBRARY_REAL "${OSMESA_LIBRARY}" REALPATH)

vantage_add_library(NAME raycast
  SRCS
    tsdf_raycaster.cpp
    mesh_renderer.cpp
    depth_protocols.cpp
  PUBLIC_LIBS vantage::fusion vantage::datasets
  PRIVATE_LIBS TBB::tbb ${CMAKE_DL_LIBS} opencv_imgproc)
target_include_directories(vantage_raycast PRIVATE ${OSMESA_INCLUDE_DIR})
target_compile_definitions(vantage_raycast PRIVATE
  VANTAGE_OSMESA_LIBRARY="${OSMESA_LIBRARY_REAL}")
