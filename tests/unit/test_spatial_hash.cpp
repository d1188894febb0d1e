// The spatial hash of boxes (geometry/spatial_hash.hpp) against brute force: every overlapping box reported
// exactly once, none that does not overlap, on both of its layouts (a dense grid when the boxes lie
// together, hashed cells when they are spread out), with boxes too large to insert, boxes far from the
// others, boxes that only touch, and boxes that overlap or miss by less than a float can tell.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "drench/geometry/spatial_hash.hpp"

namespace drench {
namespace {

Aabb box_at(const Vec3& c, const Vec3& half) {
  Aabb b;
  b.add(c - half);
  b.add(c + half);
  return b;
}

std::vector<uint32_t> brute_force(const std::vector<Aabb>& boxes, const Aabb& q) {
  std::vector<uint32_t> ids;
  for (uint32_t i = 0; i < boxes.size(); ++i)
    if (boxes[i].overlaps(q)) ids.push_back(i);
  return ids;
}

// The ids a query reports, sorted; fails the test if one is reported twice.
std::vector<uint32_t> reported(const SpatialHash& hash, const Aabb& q) {
  std::vector<uint32_t> ids;
  hash.query(q, [&](uint32_t id) { ids.push_back(id); });
  std::sort(ids.begin(), ids.end());
  EXPECT_TRUE(std::adjacent_find(ids.begin(), ids.end()) == ids.end()) << "an id reported twice";
  return ids;
}

struct Scene {
  std::vector<Aabb> boxes, queries;
};

// n small boxes in a unit cube, every other one instead spread over a cube of edge `spread` when that is
// larger than 1 (the hashed layout), a few large ones, and queries of about the size of a cell alike.
Scene random_scene(int n, double spread, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1), r(0.001, 0.01);
  auto where = [&](int i) -> Vec3 { return (i % 2 ? spread : 1.0) * Vec3(u(rng), u(rng), u(rng)); };
  Scene s;
  for (int i = 0; i < n; ++i) s.boxes.push_back(box_at(where(i), Vec3(r(rng), r(rng), r(rng))));
  for (int i = 0; i < 5; ++i) s.boxes.push_back(box_at(Vec3(u(rng), u(rng), u(rng)), Vec3::Constant(0.4)));
  for (int i = 0; i < 400; ++i) s.queries.push_back(box_at(where(i), Vec3::Constant(0.01 + 0.02 * u(rng))));
  s.queries.push_back(box_at(Vec3::Constant(0.5), Vec3::Constant(2)));  // covers everything
  return s;
}

void expect_brute_force(const Scene& s, double cell) {
  SpatialHash hash;
  hash.build(s.boxes, cell);
  long hits = 0;
  for (const Aabb& q : s.queries) {
    const std::vector<uint32_t> want = brute_force(s.boxes, q);
    EXPECT_EQ(reported(hash, q), want);
    hits += static_cast<long>(want.size());
  }
  EXPECT_GT(hits, 0);  // the queries do meet boxes
}

TEST(SpatialHash, boxes_lying_together_are_found_as_by_brute_force) {
  expect_brute_force(random_scene(4000, 1.0, 1), 0.02);
  expect_brute_force(random_scene(4000, 1.0, 2), 0.005);  // boxes span several cells
}

TEST(SpatialHash, boxes_spread_far_apart_are_found_as_by_brute_force) {
  expect_brute_force(random_scene(4000, 1e4, 3), 0.02);
}

TEST(SpatialHash, a_box_far_from_the_others_and_boxes_too_large_to_insert_are_found) {
  Scene s = random_scene(500, 1.0, 4);
  s.boxes.push_back(box_at(Vec3(3e7, -2e7, 1e7), Vec3::Constant(0.001)));  // beyond 32-bit cells at cell 0.01
  s.boxes.push_back(box_at(Vec3::Constant(0.5), Vec3::Constant(1e3)));     // many cells: the oversized list
  s.queries.push_back(box_at(Vec3(3e7, -2e7, 1e7), Vec3::Constant(0.5)));
  s.queries.push_back(box_at(Vec3(3e7 + 0.2, -2e7, 1e7), Vec3::Constant(0.1)));  // misses it
  expect_brute_force(s, 0.01);
  SpatialHash hash;
  hash.build(s.boxes, 0.01);
  EXPECT_EQ(reported(hash, s.queries[s.queries.size() - 2]),
            (std::vector<uint32_t>{505}));  // the far box alone
}

TEST(SpatialHash, a_box_far_below_the_others_on_every_axis_is_found_and_leaves_the_others_found) {
  Scene s = random_scene(500, 1.0, 5);
  s.boxes.insert(s.boxes.begin(), box_at(Vec3::Constant(-3e7), Vec3::Constant(0.001)));  // id 0, far below
  s.queries.push_back(box_at(Vec3::Constant(-3e7), Vec3::Constant(0.5)));
  expect_brute_force(s, 0.01);
}

TEST(SpatialHash, boxes_that_touch_or_overlap_by_less_than_a_float_are_reported) {
  // A box that shares one face with the query (lo == hi exactly), and boxes one double ulp inside and
  // outside it, at coordinates where a float ulp is a million times coarser.
  const double x = 0.3;
  std::vector<Aabb> boxes;
  auto slab = [](double lo, double hi) {
    Aabb b;
    b.add(Vec3(lo, 0.0, 0.0));
    b.add(Vec3(hi, 0.01, 0.01));
    return b;
  };
  boxes.push_back(slab(x, x + 0.01));                       // touches
  boxes.push_back(slab(std::nextafter(x, 1.0), x + 0.01));  // one double ulp apart
  boxes.push_back(slab(std::nextafter(x, 0.0), x + 0.01));  // overlaps by one ulp
  boxes.push_back(slab(x + 1e-9, x + 0.01));                // apart by far less than a float ulp
  const Aabb q = slab(x - 0.01, x);
  SpatialHash hash;
  hash.build(boxes, 0.004);
  EXPECT_EQ(reported(hash, q), (std::vector<uint32_t>{0, 2}));
  EXPECT_EQ(brute_force(boxes, q), (std::vector<uint32_t>{0, 2}));
}

TEST(SpatialHash, an_empty_build_and_empty_boxes_report_nothing) {
  SpatialHash hash;
  hash.build({}, 0.01);
  EXPECT_TRUE(reported(hash, box_at(Vec3::Zero(), Vec3::Constant(1))).empty());
  std::vector<Aabb> boxes(3);  // empty boxes
  boxes.push_back(box_at(Vec3::Zero(), Vec3::Constant(0.001)));
  hash.build(boxes, 0.01);
  EXPECT_EQ(reported(hash, box_at(Vec3::Zero(), Vec3::Constant(1))), (std::vector<uint32_t>{3}));
  EXPECT_TRUE(reported(hash, Aabb{}).empty());
}

}  // namespace
}  // namespace drench
