#pragma once
/// @file
/// Triangle meshes: marching cubes on the TSDF and binary PLY files.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "fusion/tsdf_volume.h"

namespace vantage {

/// An indexed triangle mesh in world coordinates. Vertices are stored relative to origin_m in
/// float (exact enough near the origin, kilometres away too); World(i) gives double positions.
struct TriangleMesh {
    Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3f> vertices;   // relative to origin_m, m
    std::vector<Eigen::Vector3f> normals;    // unit, pointing to free space (+SDF); may be empty
    std::vector<Eigen::Matrix<std::uint8_t, 3, 1>> colors;  // RGB; may be empty
    std::vector<Eigen::Vector3i> triangles;  // counter-clockwise seen from free space

    Eigen::Vector3d World(std::size_t i) const { return origin_m + vertices[i].cast<double>(); }
    bool empty() const { return triangles.empty(); }
};

/// Marching cubes over the TSDF's zero level. A cell is meshed only when all 8 corner voxels
/// have weight > options().min_weight, so unobserved space never makes surfaces. Vertices lie
/// on the cell edges at the linear zero crossing and are shared between cells (watertight where
/// observed); normals are area-weighted face normals; colours are interpolated along the edge.
/// Parallel over leaves, deterministic.
TriangleMesh ExtractMesh(const TsdfVolume& volume);

/// Writes a binary little-endian PLY (x y z float, nx ny nz float, red green blue uchar, faces
/// as uchar count + int indices), readable by Open3D and MeshLab. World coordinates. Written to
/// a temporary name and renamed.
/// @throws vantage::IoError if the file cannot be written.
void WritePly(const std::string& path, const TriangleMesh& mesh);

/// Reads a PLY with float or double x y z, optional normals and uchar colours, triangle faces
/// (binary little-endian or ASCII), e.g. WritePly's output, Open3D's or Replica's GT mesh.
/// Vertices come back relative to origin_m = 0.
/// @throws vantage::IoError on a missing or malformed file.
TriangleMesh ReadPly(const std::string& path);

}  // namespace vantage
