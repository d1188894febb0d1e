// The persistent box index of the coupler's broad phase (geometry/box_index.hpp): queries against brute
// force over boxes that drift, jump and grow across updates; answers independent of the update history;
// boxes that stay within their fat boxes cost no re-insertion.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "drench/geometry/box_index.hpp"

namespace drench {
namespace {

Aabb box_at(const Vec3& c, double r) {
  Aabb b;
  b.add(c - Vec3::Constant(r));
  b.add(c + Vec3::Constant(r));
  return b;
}

std::vector<uint32_t> brute_force(const std::vector<Aabb>& boxes, const Aabb& q) {
  std::vector<uint32_t> ids;
  for (uint32_t i = 0; i < boxes.size(); ++i)
    if (boxes[i].overlaps(q)) ids.push_back(i);
  return ids;
}

std::vector<uint32_t> query(const BoxIndex& index, const Aabb& q) {
  std::vector<uint32_t> ids = {12345};  // query appends: what was there stays
  index.query(q, ids);
  EXPECT_EQ(ids.front(), 12345u);
  ids.erase(ids.begin());
  return ids;
}

struct Drift {
  std::mt19937_64 rng{3};
  std::vector<Vec3> centers;
  std::vector<double> radii;
  explicit Drift(int n) {
    std::uniform_real_distribution<double> u(0, 1), r(0.005, 0.02);
    for (int i = 0; i < n; ++i) centers.emplace_back(u(rng), u(rng), 0.1 * u(rng)), radii.push_back(r(rng));
  }
  std::vector<Aabb> boxes() const {
    std::vector<Aabb> b;
    for (size_t i = 0; i < centers.size(); ++i) b.push_back(box_at(centers[i], radii[i]));
    return b;
  }
  void step(double drift, double jump_fraction) {
    std::uniform_real_distribution<double> d(-drift, drift), u(0, 1);
    for (Vec3& c : centers) {
      c += Vec3(d(rng), d(rng), d(rng));
      if (u(rng) < jump_fraction) c = Vec3(u(rng), u(rng), 0.1 * u(rng));
    }
  }
};

TEST(BoxIndex, queries_match_brute_force_across_updates) {
  Drift drift(3000);
  BoxIndex index;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.1, 1.1), r(0, 0.05);
  long found = 0;
  for (int round = 0; round < 20; ++round) {
    const std::vector<Aabb> boxes = drift.boxes();
    index.update(boxes);
    ASSERT_EQ(index.size(), boxes.size());
    for (int q = 0; q < 200; ++q) {
      const Aabb box = box_at(Vec3(u(rng), u(rng), 0.1 * u(rng)), r(rng));
      const std::vector<uint32_t> expected = brute_force(boxes, box);
      EXPECT_EQ(query(index, box), expected) << "round " << round << ", query " << q;
      found += static_cast<long>(expected.size());
    }
    drift.step(0.003, 0.01);
  }
  EXPECT_GT(found, 1000) << "the queries must find boxes";
  // A huge query box and one outside everything.
  EXPECT_EQ(query(index, box_at(Vec3(0.5, 0.5, 0.05), 10)).size(), drift.centers.size());
  EXPECT_TRUE(query(index, box_at(Vec3(5, 5, 5), 0.01)).empty());
}

TEST(BoxIndex, answers_do_not_depend_on_the_update_history) {
  Drift a(500);
  BoxIndex walked, fresh;
  for (int round = 0; round < 10; ++round) {
    walked.update(a.boxes());
    a.step(0.004, 0.05);
  }
  const std::vector<Aabb> boxes = a.boxes();
  walked.update(boxes);
  fresh.update(boxes);
  for (uint32_t i = 0; i < boxes.size(); i += 7) {
    Aabb q = boxes[i];
    q.inflate(0.01);
    EXPECT_EQ(query(walked, q), query(fresh, q)) << "box " << i;
    EXPECT_EQ(query(fresh, q), brute_force(boxes, q));
  }
}

TEST(BoxIndex, boxes_within_their_fat_boxes_are_not_reinserted) {
  Drift slow(1000);
  BoxIndex index;
  EXPECT_EQ(index.update(slow.boxes()), 1000u) << "the first update inserts everything";
  const double margin = 0.25 * index.cell_size();
  slow.step(0.1 * margin, 0.0);  // drift within the margin
  EXPECT_EQ(index.update(slow.boxes()), 0u);
  slow.step(0.0, 0.02);  // a few boxes jump away
  const size_t moved = index.update(slow.boxes());
  EXPECT_GT(moved, 0u);
  EXPECT_LT(moved, 100u);
  // One box grows inside a round (a reserved box that impulses made grow).
  Aabb grown = slow.boxes()[0];
  grown.inflate(0.2);
  index.update_one(0, grown);
  std::vector<Aabb> boxes = slow.boxes();
  boxes[0] = grown;
  const Aabb far = box_at(grown.hi, 0.001);
  EXPECT_EQ(query(index, far), brute_force(boxes, far));
  EXPECT_FALSE(query(index, far).empty());
}

TEST(BoxIndex, empty_and_huge_boxes) {
  std::vector<Aabb> boxes = {Aabb{}, box_at(Vec3::Zero(), 1e6), box_at(Vec3(0.1, 0, 0), 0.01)};
  for (int i = 0; i < 50; ++i) boxes.push_back(box_at(Vec3(0.02 * i, 0, 0), 0.005));
  BoxIndex index;
  index.update(boxes);
  const Aabb q = box_at(Vec3(0.1, 0, 0), 0.001);
  EXPECT_EQ(query(index, q), brute_force(boxes, q));
  EXPECT_EQ(query(index, q).front(), 1u) << "the huge box overlaps everything";
  boxes[0] = box_at(Vec3(0.1, 0, 0), 0.002);  // the empty box appears
  boxes[1] = Aabb{};                          // the huge one vanishes
  index.update(boxes);
  EXPECT_EQ(query(index, q), brute_force(boxes, q));
  EXPECT_EQ(query(index, q).front(), 0u);
}

}  // namespace
}  // namespace drench
