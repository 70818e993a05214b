vantage_add_library(NAME fusion
  SRCS
    tsdf_volume.cpp
    tsdf_integrate.cpp
    marching_cubes.cpp
    ply_io.cpp
    mesh_eval.cpp
  PUBLIC_LIBS vantage::core OpenVDB::openvdb
  PRIVATE_LIBS TBB::tbb)
