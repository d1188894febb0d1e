#pragma once
// Exact intersection tests between closed triangles and segments, and the intersecting-pair count between
// two triangle meshes (`drench intersections`, the proof that a fluid surface never cuts the cloth).
#include <cstddef>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench {

// True when the closed triangles (p0, p1, p2) and (q0, q1, q2) share at least one point; touching at a
// vertex or along an edge counts. Exact for all finite input: every decision is an orient3d / orient2d
// sign. Non-coplanar triangles follow Guigue & Devillers 2003 ("Fast and robust triangle-triangle overlap
// test using orientation predicates"); coplanar ones are projected along an axis on which their plane
// projects one-to-one and tested for a separating edge line. A zero-area triangle is its own segment (or
// point): it intersects the other triangle iff one of its edges does.
bool triangles_intersect(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& q0, const Vec3& q1,
                         const Vec3& q2);

// True when the closed segment (a, b) and the closed triangle (t0, t1, t2) share a point. Exact; a == b
// (a point) and zero-area triangles are allowed.
bool segment_intersects_triangle(const Vec3& a, const Vec3& b, const Vec3& t0, const Vec3& t1,
                                 const Vec3& t2);

// Number of pairs (triangle of A, triangle of B) that intersect in the sense of triangles_intersect.
//
// va: #VA positions of mesh A; ta: #TA triangles indexing va; likewise vb, tb for mesh B. Pairs within one
// mesh are not considered. Candidates come from a sort-and-sweep of the triangles' (exact, closed)
// bounding boxes along the axis on which the two meshes extend furthest; only overlapping boxes reach the
// exact test. Throws std::out_of_range naming the mesh and triangle when an index is outside its vertex
// list.
std::size_t count_intersecting_pairs(const std::vector<Vec3>& va, const std::vector<Tri>& ta,
                                     const std::vector<Vec3>& vb, const std::vector<Tri>& tb);

}  // namespace drench
