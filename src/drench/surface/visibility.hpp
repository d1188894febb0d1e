#pragma once
// The cloth as seen by the surface reconstruction (paper §4, Figure 2): which particles a grid node can
// see, how far a node is from the cloth, and which fluid triangles touch it.
#include <array>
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

  // The cloth near one row of nodes (the same y and z, x from x0 to x1), shared by the views of its nodes:
  // the triangles whose boxes meet the row's nodes' boxes grown by R, each with its box's extent along x
  // and the squared distance of its box from the row's line (in y and z).
  struct RowView {
    double y = 0, z = 0, R = 0;
    std::size_t count = 0;  // the first `count` entries of each array are the row's (the arrays only grow)
    std::vector<uint32_t> triangles;
    std::vector<double> lo_x, hi_x, yz2;
    bool empty() const { return count == 0; }
  };
  // Replaces `row` with the row's view of the triangles in `from` (which must hold every triangle whose box
  // meets the box of the row's nodes grown by R).
  void row_view(double x0, double x1, double y, double z, double R, std::span<const uint32_t> from,
                RowView& row) const;

  // One node's view of its candidate triangles, for many visibility tests from that node: the candidates
  // whose boxes lie within `keep` of the node (no farther one can hide a particle within `keep`, nor be
  // within δ <= `keep`), the distance of each box from the node (a lower bound of its distance) and a slab
  // that holds them all.
  struct NodeView {
    static constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
    Vec3 node;
    Aabb reach;  // the node's box grown by R: the triangles whose boxes meet it are its candidates
    std::vector<uint32_t> triangles;  // the first `count` are the kept candidates
    std::vector<double> bound2;       // squared distance from the node to each one's box
    std::size_t count = 0;
    std::span<const uint32_t> kept() const { return {triangles.data(), count}; }
    uint32_t nearest = kNone;   // the kept candidate whose box is nearest
    uint32_t last_hit = kNone;  // the triangle that hid the last hidden particle
    // Every kept candidate's vertices have axis . v in [bottom, top] (margins included). When the node lies
    // outside that slab, `above` or `below` is its side's bound: a particle on the node's side of it is
    // seen without a test. Both infinite when the node lies inside the slab.
    Vec3 axis = Vec3::UnitY();
    double level = 0, bottom = 0, top = 0;  // axis . node, and the slab
    double slack = 0;                       // far more than the rounding of a projection on the axis
    double above = std::numeric_limits<double>::infinity(), below = -std::numeric_limits<double>::infinity();
  };
  // Replaces `view` with the view of node (x, row.y, row.z) of `row`, keeping the candidates within `keep`
  // (>= R), without a slab. Returns whether the node has a candidate at all (near() of its box grown by R
  // is not empty), kept or not.
  bool view(double x, const RowView& row, double keep, NodeView& view) const;
  // Sets the view's slab (until then occluded() tests every particle).
  void slab(NodeView& view) const;
  // occluded(view.node, particle, candidates) for a particle within R of the node: a short walk over the
  // mesh from `hint` (the triangle that hid this particle from an earlier node; else the one that hid the
  // last hidden particle, else the nearest candidate) finds most hiding triangles; else only the kept
  // candidates whose boxes meet the part of the segment within the slab are tested (a triangle of the slab
  // can meet the segment nowhere else). The answer does not depend on `hint`, which is set to the hiding
  // triangle.
  bool occluded(NodeView& view, const Vec3& particle, uint32_t& hint) const {
    // The segment stays on the node's side of the slab that holds every kept candidate.
    const double tp = view.axis.dot(particle);
    if (tp > view.above || tp < view.below) return false;
    return occluded_past(view, particle, tp, hint);
  }
  // distance(view.node, candidates) <= delta (delta <= keep), computing exact distances only for the boxes
  // within delta.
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
  std::vector<std::array<Vec3, 3>> corners_;  // each triangle's vertices
  std::vector<double> magnitude_;             // the largest |coordinate| of each triangle's vertices
  double scale_ = 0;                          // ... of any vertex
  // neighbour_[3 f + e]: the triangle across edge (t[e], t[e + 1]) of triangle f; NodeView::kNone on a border
  // or an edge of more than two triangles.
  std::vector<uint32_t> neighbour_;
  // Each triangle's edges (t[e], t[e + 1]) as lines: direction t[e + 1] - t[e] and moment t[e] x t[e + 1].
  struct Line {
    Vec3 direction, moment;
  };
  std::vector<std::array<Line, 3>> edges_;
  void build_neighbours();
  // A candidate that hides `particle` from the view's node, looked for by walking from triangle f across
  // the edges the segment's line passes outside of; NodeView::kNone when a few steps do not find one.
  uint32_t walk(const NodeView& view, const Vec3& particle, uint32_t f) const;
  // occluded() for a particle at tp = axis . particle that the slab does not clear.
  bool occluded_past(NodeView& view, const Vec3& particle, double tp, uint32_t& hint) const;
  // The box of the part of the segment node -> particle (at tp = axis . particle) within the view's slab.
  Aabb crossing(const NodeView& view, const Vec3& particle, double tp) const;
  // Whether the closed segment node -> particle meets triangle f, given sn = n . (node - x0) (exact where
  // the plane test is not certain).
  bool hides(uint32_t f, double sn, const Vec3& node, const Vec3& particle) const;
  SpatialHash hash_;
};

}  // namespace drench
