#pragma once
// Stanford PLY: particles in (what splashsurf and SPlisHSPlasH write) and out (Blender), triangle meshes out.
#include <filesystem>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"
#include "drench/io/frames.hpp"

namespace drench {

// Reads the `vertex` element of a PLY file: ascii, binary_little_endian or binary_big_endian, any numeric
// property types. x, y, z are the positions; vx, vy, vz (all three) the velocities; an integer `id` the ids;
// every other property a scalar. Elements after the vertices are skipped (elements before them must have no
// list properties). Throws std::runtime_error naming the file on a bad header, missing x/y/z, or a file
// that ends early.
ParticleFrame read_particles_ply(const std::filesystem::path& file);
// Its positions alone.
std::vector<Vec3> read_points_ply(const std::filesystem::path& file);

// Writes #P particles as binary little-endian PLY that Blender, meshio and ParaView open: `element vertex
// #P` with double x y z, double vx vy vz, `int id` (when ids are given, see ParticleIds in frames.hpp) and a
// double property per scalar array. The file appears complete or not at all. Throws std::invalid_argument
// on wrong lengths, bad names or ids, std::runtime_error naming the file when it cannot be written.
void write_particles_ply(const std::filesystem::path& file, std::span<const Vec3> positions,
                         std::span<const Vec3> velocities, const PointScalars& scalars = {},
                         ParticleIds ids = {});

// Writes a triangle mesh (#V positions, #F zero-based indices) as binary little-endian PLY with double
// vertices and int indices. Throws std::invalid_argument on an index outside [0, #V), std::runtime_error
// naming the file when it cannot be written.
void write_mesh_ply(const std::filesystem::path& file, std::span<const Vec3> vertices,
                    std::span<const Tri> triangles);

}  // namespace drench
