#pragma once
// The cloth as seen by the surface reconstruction (paper §4, Figure 2): which particles a grid node can
// see, how far a node is from the cloth, and which fluid triangles touch it.
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "drench/geometry/spatial_hash.hpp"
#include "drench/geometry/vec.hpp"

namespace drench {

class ClothVisibility {
 public:
  // vertices: #V positions; triangles: #F triangles indexing them (std::out_of_range otherwise). The
  // triangles' boxes go into a spatial hash with cells of `cell_size` (> 0), about the kernel support.
  // Both spans must outlive the object.
  ClothVisibility(std::span<const Vec3> vertices, std::span<const Tri> triangles, double cell_size);

  bool empty() const { return triangles_.empty(); }

  // Replaces `out` with the ids of the triangles whose boxes overlap `box`.
  void near(const Aabb& box, std::vector<uint32_t>& out) const;
  // Replaces `out` with the ids in `from` whose boxes overlap `box` (the same set as near(box) when `from`
  // holds every triangle near a box that contains `box`).
  void near(const Aabb& box, std::span<const uint32_t> from, std::vector<uint32_t>& out) const;

  // Visibility criterion: true when the closed segment node -> particle meets one of the candidate
  // triangles (exact test; touching counts as hidden).
  bool occluded(const Vec3& node, const Vec3& particle, std::span<const uint32_t> candidates) const;

  // One node's view of its candidate triangles, for many visibility tests from that node: the distance of
  // each candidate's box from the node (a lower bound of its distance) and a slab that holds them all.
  struct NodeView {
    Vec3 node;
    std::vector<uint32_t> triangles;
    std::vector<double> bound2;  // squared distance from the node to each triangle's box
    std::size_t last_hit = 0;    // the candidate that hid the last hidden particle
    // Every candidate's vertices have axis . v in [below, above] (margins included) and the node lies
    // outside that slab: a particle on the node's side of it is seen without a test. Both infinite when
    // the node lies inside the slab.
    Vec3 axis = Vec3::UnitY();
    double above = std::numeric_limits<double>::infinity(), below = -std::numeric_limits<double>::infinity();
  };
  // Replaces `view` with x's view of `candidates`.
  void view(const Vec3& x, std::span<const uint32_t> candidates, NodeView& view) const;
  // occluded(view.node, particle, candidates) for the particle at squared distance d2 from the node: only
  // the triangles whose boxes lie within sqrt(d2) are tested (a segment cannot reach a farther one).
  bool occluded(NodeView& view, const Vec3& particle, double d2) const;
  // distance(view.node, candidates) <= delta, computing exact distances only for the boxes within delta.
  bool within(const NodeView& view, double delta) const;

  // Distance from x to the closest candidate triangle (infinity when there is none).
  double distance(const Vec3& x, std::span<const uint32_t> candidates) const;

  // True when the closed triangle (a, b, c) meets one of the candidate triangles (exact).
  bool intersects(const Vec3& a, const Vec3& b, const Vec3& c, std::span<const uint32_t> candidates) const;

 private:
  std::span<const Vec3> vertices_;
  std::span<const Tri> triangles_;
  std::vector<Aabb> boxes_;
  struct Plane {
    Vec3 normal, origin;  // unnormalised (x1 - x0) x (x2 - x0), and x0
    double tolerance;     // |n . (x - x0)| above this is a certain side for any x within reach
  };
  std::vector<Plane> planes_;
  void set_slab(NodeView& view) const;
  // Whether the closed segment node -> particle meets triangle f, given sn = n . (node - x0) and the
  // segment's box.
  bool hides(uint32_t f, double sn, const Vec3& node, const Vec3& particle, const Aabb& seg) const;
  SpatialHash hash_;
};

}  // namespace drench
