// The runtime end to end: drench-coupler and real participant processes over shm and dds, compared bit
// for bit with the in-process Coupler, and every fault of the runtime's contract (a peer killed with
// SIGKILL, a peer that stops answering, bad declarations and bad data). Each test runs under a watchdog.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "child_process.hpp"
#include "drench/coupling/coupler.hpp"
#include "drench/transport/link.hpp"
#include "drench/version.h"
#include "scripted.hpp"
#include "session.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using Ms = std::chrono::milliseconds;

// The same run in process: what each participant must have received, in its record format.
std::vector<std::string> reference_records(int windows) {
  std::vector<Scripted> bodies = {make_fluid(400, 5, 20), make_cloth(12), make_plate()};
  std::vector<std::string> records(bodies.size());
  Coupler coupler{CouplingParams{}};
  std::vector<std::vector<Vec3>> x1(bodies.size());
  for (int k = 0; k < windows; ++k) {
    std::vector<BodyView> views;
    for (size_t b = 0; b < bodies.size(); ++b) {
      begin_window(bodies[b], k);
      candidate(bodies[b], kDt, x1[b]);
    }
    for (size_t b = 0; b < bodies.size(); ++b)
      views.push_back({bodies[b].x, x1[b], bodies[b].w, bodies[b].triangles});
    const CouplingResult r = coupler.couple(views, kDt);
    for (size_t b = 0; b < bodies.size(); ++b) {
      std::vector<transport::WireCorrection> wire;
      for (const Correction& c : r.corrections[b])
        wire.push_back({static_cast<uint32_t>(c.index), 0, {c.velocity[0], c.velocity[1], c.velocity[2]}});
      const uint64_t head[2] = {static_cast<uint64_t>(k), wire.size()};
      records[b].append(reinterpret_cast<const char*>(head), sizeof head);
      records[b].append(reinterpret_cast<const char*>(wire.data()), wire.size() * sizeof(wire[0]));
      apply(bodies[b], x1[b], wire, kDt);
    }
  }
  return records;
}

class Runtime : public ::testing::TestWithParam<std::string> {};

TEST_P(Runtime, three_participants_get_bitwise_the_corrections_of_the_in_process_coupler) {
  Watchdog dog(60s, "three participants");
  Session s(GetParam(), "bitwise");
  const int windows = 40;
  const auto peers = three_peers();
  auto daemon = s.daemon(s.scene(peers, windows));
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  ASSERT_EQ(daemon->wait_for(40s), 0) << daemon->log();
  for (auto& k : kids) EXPECT_EQ(k->wait_for(5s), 0) << k->log();
  const auto want = reference_records(windows);
  size_t touched = 0;
  for (size_t i = 0; i < peers.size(); ++i) {
    const std::string got = s.record(peers[i].name);
    EXPECT_EQ(got.size(), want[i].size()) << peers[i].name;
    EXPECT_TRUE(got == want[i]) << peers[i].name << ": corrections differ from the in-process Coupler";
    touched += got.size() - windows * 16;
  }
  EXPECT_GT(touched, 0u) << "no correction at all: the scene does not test anything";
  const auto sum = s.summary();
  EXPECT_EQ(sum["leaks"], 0);
  EXPECT_EQ(sum["windows"], windows);
  EXPECT_EQ(sum["transport"], GetParam());
  EXPECT_EQ(sum["particles_max"], 400 + 20 * windows);
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// The dummies in both schemes: the C plate declares that it repeats windows; the implicit scheme then
// hands it every window with contact again until the impulses on it converge, the explicit one never.
void run_dummies(const std::string& transport, const std::string& scheme) {
  Watchdog dog(60s, "solver dummies, " + scheme);
  Session s(transport, "dummies");
  const std::string scene = std::string(DRENCH_SOURCE_DIR) + "/examples/dummy_plate.json";
  std::vector<std::string> env = {"CYCLONEDDS_URI=file://" DRENCH_DDS_LOOPBACK_CONFIG};
  auto daemon = s.daemon(scene, {"--set", "coupling.scheme=" + scheme});
  Child water({kBin + "/drench-solverdummy-cpp", "water", s.uri()}, s.dir() / "water.log", env);
  Child plate({kBin + "/drench-solverdummy-c", "plate", s.uri()}, s.dir() / "plate.log", env);
  ASSERT_EQ(daemon->wait_for(40s), 0) << daemon->log();
  ASSERT_EQ(water.wait_for(5s), 0) << water.log();
  ASSERT_EQ(plate.wait_for(5s), 0) << plate.log();
  // 100 windows of free fall from 2 cm would end 2.9 cm below the plate; the plate holds the particles.
  const std::string log = water.log();
  const size_t at = log.find("y = ");
  ASSERT_NE(at, std::string::npos) << log;
  EXPECT_GT(std::stod(log.substr(at + 4)), 0.0) << log;
  const auto sum = s.summary();
  EXPECT_EQ(sum["leaks"], 0);
  EXPECT_NE(plate.log().find("done after 100 windows"), std::string::npos) << plate.log();
  const auto& implicit = sum["coupling"]["implicit"];
  EXPECT_EQ(implicit["scheme"], scheme);
  if (scheme == "explicit") {
    EXPECT_NE(plate.log().find("and 0 repeats"), std::string::npos) << plate.log();
  } else {
    // A static plate answers every repeat with the same state, so the impulses on it form an affine map
    // (constant) that the secant solves in one step: pass 2 takes the last window's impulses (or Aitken's
    // first factor), pass 3 the secant's answer J_in = J_out, and pass 3 or 4 finds them equal.
    EXPECT_EQ(plate.log().find("and 0 repeats"), std::string::npos) << plate.log();
    EXPECT_EQ(implicit["windows_not_converged"], 0);
    EXPECT_LE(implicit["residual_max"].get<double>(), 1e-3);
    EXPECT_GE(implicit["iterations_max"].get<int>(), 3);
    EXPECT_LE(implicit["iterations_max"].get<int>(), 4);
    long passes = 0;
    for (const auto& k : implicit["iterations"]) passes += k.get<long>();
    const size_t at_r = plate.log().find("windows and ");
    ASSERT_NE(at_r, std::string::npos);
    EXPECT_EQ(std::stol(plate.log().substr(at_r + 12)), passes - 100) << "each pass after a window's first is a repeat";
  }
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST_P(Runtime, solver_dummies_in_cpp_and_c_run_the_example_scene) { run_dummies(GetParam(), "explicit"); }
TEST_P(Runtime, solver_dummies_repeat_windows_in_the_implicit_scheme) { run_dummies(GetParam(), "implicit"); }

// --- faults ------------------------------------------------------------------------------------------

class Fault : public ::testing::TestWithParam<std::string> {};

// Kills participant `victim` (or the daemon when victim < 0) at window 5; the others must exit non-zero
// within 2 s naming it, and the same session must run cleanly right after.
void kill_and_rerun(const std::string& transport, int victim) {
  Session s(transport, "kill");
  const auto peers = three_peers();
  const fs::path scene = s.scene(peers, 400);
  auto daemon = s.daemon(scene);
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  ASSERT_TRUE(kids[0]->wait_for_log("window 5\n", 20s)) << kids[0]->log();
  const auto t_kill = std::chrono::steady_clock::now();
  const std::string dead = victim < 0 ? "drench-coupler" : peers[victim].name;
  (victim < 0 ? *daemon : *kids[victim]).signal(SIGKILL);
  std::vector<Child*> others;
  if (victim >= 0) others.push_back(daemon.get());
  for (int i = 0; i < 3; ++i)
    if (i != victim) others.push_back(kids[i].get());
  for (Child* c : others) {
    const auto rc = c->wait_for(2500ms - std::chrono::duration_cast<Ms>(std::chrono::steady_clock::now() - t_kill));
    ASSERT_TRUE(rc.has_value()) << "still running 2 s after " << dead << " was killed:\n" << c->log();
    EXPECT_NE(*rc, 0) << c->log();
    EXPECT_NE(c->log().find(dead), std::string::npos) << "the message does not name " << dead << ":\n" << c->log();
  }
  (victim < 0 ? *daemon : *kids[victim]).wait_for(2s);
  EXPECT_TRUE(leftover_segments(s.session()).empty());

  // The same session name works again at once.
  const fs::path again = s.scene(peers, 10);
  auto daemon2 = s.daemon(again);
  std::vector<std::unique_ptr<Child>> kids2;
  for (const Peer& p : peers) kids2.push_back(s.participant(p, p.name + "_again"));
  EXPECT_EQ(daemon2->wait_for(30s), 0) << daemon2->log();
  for (auto& k : kids2) EXPECT_EQ(k->wait_for(5s), 0) << k->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST_P(Fault, sigkill_of_a_fluid_participant_stops_everyone_within_2s) {
  Watchdog dog(60s, "kill fluid");
  kill_and_rerun(GetParam(), 0);
}
TEST_P(Fault, sigkill_of_a_cloth_participant_stops_everyone_within_2s) {
  Watchdog dog(60s, "kill cloth");
  kill_and_rerun(GetParam(), 1);
}
TEST_P(Fault, sigkill_of_the_daemon_stops_every_participant_within_2s) {
  Watchdog dog(60s, "kill daemon");
  kill_and_rerun(GetParam(), -1);
}

TEST_P(Fault, a_participant_that_dies_on_its_own_is_named) {
  Watchdog dog(40s, "self kill");
  Session s(GetParam(), "selfkill");
  auto peers = three_peers();
  peers[2].args = {"--kill-self-at", "3"};
  auto daemon = s.daemon(s.scene(peers, 200));
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  const auto rc = daemon->wait_for(20s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 3) << daemon->log();
  EXPECT_NE(daemon->log().find("'plate'"), std::string::npos) << daemon->log();
  for (int i = 0; i < 2; ++i) {
    const auto r = kids[i]->wait_for(3s);
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(*r, 3) << kids[i]->log();
    EXPECT_NE(kids[i]->log().find("plate"), std::string::npos) << kids[i]->log();
  }
  kids[2]->wait_for(2s);
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// A participant that hangs (its heartbeat still running) is timed out by the window deadline; one that is
// stopped (SIGSTOP: no heartbeat either) by the heartbeat deadline.
void unresponsive(const std::string& transport, const std::string& how) {
  Session s(transport, how.substr(2));
  auto peers = three_peers();
  peers[1].args.insert(peers[1].args.end(), {how, "4"});
  const nlohmann::json runtime = {{"window_timeout_ms", 1500}, {"heartbeat_ms", 700}};
  auto daemon = s.daemon(s.scene(peers, 300, runtime));
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  ASSERT_TRUE(kids[1]->wait_for_log("window 4\n", 20s)) << kids[1]->log();
  const auto t = std::chrono::steady_clock::now();
  const auto rc = daemon->wait_for(5s);
  ASSERT_TRUE(rc.has_value()) << daemon->log();
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  EXPECT_EQ(*rc, 3) << daemon->log();
  EXPECT_LT(waited, 1.5 + 2.0);
  EXPECT_NE(daemon->log().find("'cloth'"), std::string::npos) << daemon->log();
  for (int i : {0, 2}) {
    const auto r = kids[i]->wait_for(2500ms);
    ASSERT_TRUE(r.has_value()) << kids[i]->log();
    EXPECT_EQ(*r, 3) << kids[i]->log();
  }
  kids[1]->signal(SIGKILL);
  kids[1]->wait_for(2s);
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST_P(Fault, a_participant_that_hangs_is_timed_out_by_the_window_deadline) {
  Watchdog dog(40s, "hang");
  unresponsive(GetParam(), "--hang-at");
}
TEST_P(Fault, a_stopped_participant_is_detected_by_its_heartbeat) {
  Watchdog dog(40s, "freeze");
  unresponsive(GetParam(), "--freeze-at");
}

// A refused participant exits with the daemon's message; the daemon waits on, and the right one joins.
void refused(const std::string& transport, const Peer& intruder, const std::string& expected_message) {
  Session s(transport, "refused");
  std::vector<Peer> peers = {{"water", "sph", "fluid", {"--points", "100"}}, {"plate", "mesh", "kinematic", {}}};
  auto daemon = s.daemon(s.scene(peers, 10));
  auto bad = s.participant(intruder, "intruder");
  const auto rc = bad->wait_for(15s);
  ASSERT_TRUE(rc.has_value()) << bad->log();
  EXPECT_EQ(*rc, 2) << bad->log();
  EXPECT_NE(bad->log().find(expected_message), std::string::npos) << bad->log();
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  EXPECT_EQ(daemon->wait_for(20s), 0) << daemon->log();
  for (auto& k : kids) EXPECT_EQ(k->wait_for(5s), 0) << k->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST_P(Fault, wrong_protocol_version_is_refused_naming_the_field) {
  Watchdog dog(40s, "version");
  refused(GetParam(), {"water", "sph", "fluid", {"--version", "99"}}, "participant 'water': field 'protocol_version' is 99");
}
// A participant whose library is another drench version (the same protocol): refused naming both.
TEST_P(Fault, library_of_another_version_is_refused_naming_both) {
  Watchdog dog(40s, "library version");
  refused(GetParam(), {"water", "sph", "fluid", {"--library-version", "0.99.0"}},
          "participant 'water': field 'library_version' is 0.99.0, the daemon is drench " DRENCH_VERSION_STRING);
}
TEST_P(Fault, unknown_participant_is_refused) {
  Watchdog dog(40s, "unknown");
  refused(GetParam(), {"stranger", "sph", "fluid", {}}, "participant 'stranger': field 'name'");
}
TEST_P(Fault, triangle_index_out_of_range_is_refused) {
  Watchdog dog(40s, "triangle");
  refused(GetParam(), {"plate", "mesh", "kinematic", {"--bad-triangle"}}, "participant 'plate': field 'triangles'");
}

TEST_P(Fault, a_second_participant_with_the_same_name_is_refused) {
  Watchdog dog(40s, "duplicate");
  Session s(GetParam(), "duplicate");
  std::vector<Peer> peers = {{"water", "sph", "fluid", {"--points", "100"}}, {"plate", "mesh", "kinematic", {}}};
  auto daemon = s.daemon(s.scene(peers, 200));
  auto first = s.participant(peers[0]);
  // Joined once the daemon accepted it; the plate is not there yet, so the session has not started.
  std::this_thread::sleep_for(500ms);
  auto second = s.participant(peers[0], "water_twin");
  const auto rc = second->wait_for(15s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 2) << second->log();
  EXPECT_NE(second->log().find("participant 'water': field 'name': a participant of that name already joined"),
            std::string::npos)
      << second->log();
  auto plate = s.participant(peers[1]);
  EXPECT_EQ(daemon->wait_for(20s), 0) << daemon->log();
  EXPECT_EQ(first->wait_for(5s), 0) << first->log();
  EXPECT_EQ(plate->wait_for(5s), 0) << plate->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// Bad data mid-run: the daemon aborts with the participant and the field, exit 2; everyone else exits.
void bad_data(const std::string& transport, const std::string& flag, int who, const std::string& message) {
  Session s(transport, "baddata");
  auto peers = three_peers();
  peers[who].args.insert(peers[who].args.end(), {flag, "3"});
  auto daemon = s.daemon(s.scene(peers, 100));
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  const auto rc = daemon->wait_for(20s);
  ASSERT_TRUE(rc.has_value()) << daemon->log();
  EXPECT_EQ(*rc, 2) << daemon->log();
  EXPECT_NE(daemon->log().find(message), std::string::npos) << daemon->log();
  for (auto& k : kids) {
    const auto r = k->wait_for(3s);
    ASSERT_TRUE(r.has_value()) << k->log();
    EXPECT_NE(*r, 0) << k->log();
    EXPECT_NE(k->log().find(message), std::string::npos) << k->log();
  }
  EXPECT_EQ(s.summary()["exit_code"], 2);
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST_P(Fault, nan_position_aborts_the_session_naming_participant_and_field) {
  Watchdog dog(40s, "nan");
  bad_data(GetParam(), "--nan-at", 0, "participant 'water': field 'x1': point 1 is not finite");
}
TEST_P(Fault, infinite_position_aborts_the_session_naming_participant_and_field) {
  Watchdog dog(40s, "inf");
  bad_data(GetParam(), "--inf-at", 1, "participant 'cloth': field 'x0': point 0 is not finite");
}
TEST_P(Fault, a_mesh_count_that_disagrees_with_its_declaration_aborts_the_session) {
  Watchdog dog(40s, "count");
  bad_data(GetParam(), "--wrong-count-at", 2, "participant 'plate': field 'count' is 3, the mesh declared 4");
}

TEST_P(Fault, a_session_name_with_path_characters_is_refused) {
  Watchdog dog(20s, "session name");
  Session s(GetParam(), "badname");
  const fs::path scene = s.scene({{"water", "sph", "fluid", {}}}, 5);
  const std::string uri = GetParam() == "shm" ? "shm://../etc/x" : "dds://0/a/b";
  Child daemon({kBin + "/drench-coupler", scene.string(), "--uri", uri}, s.dir() / "coupler.log");
  EXPECT_EQ(daemon.wait_for(10s), 2) << daemon.log();
  EXPECT_NE(daemon.log().find("no path characters"), std::string::npos) << daemon.log();
  Child p({kBin + "/drench-test-participant", "--name", "water", "--uri", uri}, s.dir() / "p.log");
  EXPECT_EQ(p.wait_for(10s), 2) << p.log();
  EXPECT_NE(p.log().find("no path characters"), std::string::npos) << p.log();
}

TEST(FaultShm, stale_segments_of_a_dead_session_are_reclaimed) {
  Watchdog dog(40s, "stale");
  Session s("shm", "stale");
  // What a session killed as a whole leaves behind: a control block of a dead daemon, a data segment.
  for (const std::string& n : {"drench." + s.session(), "drench." + s.session() + ".s0.g0"}) {
    std::ofstream(fs::path("/dev/shm") / n) << std::string(4096, '\1');
  }
  std::vector<Peer> peers = {{"water", "sph", "fluid", {"--points", "50"}}, {"plate", "mesh", "kinematic", {}}};
  auto daemon = s.daemon(s.scene(peers, 5));
  std::vector<std::unique_ptr<Child>> kids;
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  EXPECT_EQ(daemon->wait_for(20s), 0) << daemon->log();
  for (auto& k : kids) EXPECT_EQ(k->wait_for(5s), 0) << k->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

TEST(FaultShm, a_second_daemon_on_a_live_session_is_refused) {
  Watchdog dog(40s, "second daemon");
  Session s("shm", "second");
  std::vector<Peer> peers = {{"water", "sph", "fluid", {"--points", "50"}}};
  const fs::path scene = s.scene(peers, 5);
  auto daemon = s.daemon(scene);
  std::this_thread::sleep_for(300ms);
  Child second({kBin + "/drench-coupler", scene.string(), "--uri", s.uri()}, s.dir() / "second.log");
  EXPECT_EQ(second.wait_for(10s), 3) << second.log();
  EXPECT_NE(second.log().find("is in use by drench-coupler"), std::string::npos) << second.log();
  auto water = s.participant(peers[0]);
  EXPECT_EQ(daemon->wait_for(20s), 0) << daemon->log();
  EXPECT_EQ(water->wait_for(5s), 0) << water->log();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// --- a hostile third process on the session's segments ------------------------------------------------

// A segment of /dev/shm as a third process maps it, to write what no participant or daemon would.
class Hostile {
 public:
  explicit Hostile(const std::string& name) {
    fd_ = shm_open(("/" + name).c_str(), O_RDWR, 0);
    struct stat st {};
    if (fd_ >= 0 && fstat(fd_, &st) == 0) size_ = static_cast<size_t>(st.st_size);
    void* p = size_ ? mmap(nullptr, size_, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, 0) : MAP_FAILED;
    base_ = p == MAP_FAILED ? nullptr : static_cast<char*>(p);
  }
  ~Hostile() {
    if (base_) munmap(base_, size_);
    if (fd_ >= 0) close(fd_);
  }
  explicit operator bool() const { return base_ != nullptr && size_ >= 4096; }
  volatile uint64_t& u64(size_t offset) { return *reinterpret_cast<volatile uint64_t*>(base_ + offset); }
  volatile uint32_t& u32(size_t offset) { return *reinterpret_cast<volatile uint32_t*>(base_ + offset); }
  void fill_random(uint64_t seed) {
    std::mt19937_64 rng(seed);
    for (size_t i = 0; i + 8 <= size_; i += 8) u64(i) = rng();
  }

 private:
  int fd_ = -1;
  size_t size_ = 0;
  char* base_ = nullptr;
};
// Byte offsets of the data segment header's fields (shm_link.cpp's DataHeader, written as a stranger would).
constexpr size_t kRoleAt = 12, kCapacityAt = 16, kCountAt = 40, kCorrectionsAt = 56;

// The /dev/shm name of the data segment in `session` whose header says role 1 (the fluid).
std::string fluid_segment(const std::string& session) {
  for (const std::string& n : leftover_segments(session)) {
    Hostile h(n);
    if (n.find(".s") != std::string::npos && h && h.u32(kRoleAt) == 1) return n;
  }
  return {};
}

// Every process ends within `limit`, by exit (no signal), with 2 or 3; the logs together name `field` of
// participant 'water' (whichever side saw it first); no segment is left.
void expect_clean_abort(const Session& s, Child& daemon, std::vector<std::unique_ptr<Child>>& kids,
                        const std::string& field, Ms limit) {
  std::string logs;
  for (Child* c : {&daemon, kids[0].get(), kids[1].get(), kids[2].get()}) {
    const auto rc = c->wait_for(limit);
    ASSERT_TRUE(rc.has_value()) << "still running:\n" << c->log();
    EXPECT_TRUE(*rc == 2 || *rc == 3) << "exit " << *rc << " (128 + signal?):\n" << c->log();
    logs += c->log();
  }
  EXPECT_NE(logs.find("participant 'water'"), std::string::npos) << logs;
  EXPECT_NE(logs.find(field), std::string::npos) << logs;
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

std::vector<Peer> three_steady_peers() {
  auto peers = three_peers();
  peers[0].args = {"--points", "400", "--seed", "5"};  // no growth: one data segment generation
  return peers;
}

// Starts the three steady peers on a 3000-window scene; true once the fluid is past window 5 (the session
// the hostile tests below tamper with).
bool start_steady(const Session& s, std::unique_ptr<Child>& daemon, std::vector<std::unique_ptr<Child>>& kids) {
  const auto peers = three_steady_peers();
  daemon = s.daemon(s.scene(peers, 3000));
  for (const Peer& p : peers) kids.push_back(s.participant(p));
  return kids[0]->wait_for_log("window 5\n", 20s);
}

// capacity + 2^61 makes 24 * capacity wrap to the old layout, so a huge count passed `count <= capacity`
// and the daemon read far past the mapping (SIGSEGV). Stopping the daemon keeps the fluid from rewriting
// count before the daemon reads it.
TEST(FaultShm, a_capacity_that_wraps_the_layout_aborts_the_session_with_exit_2_naming_the_field) {
  Watchdog dog(60s, "capacity wrap");
  Session s("shm", "capacity");
  std::unique_ptr<Child> daemon;
  std::vector<std::unique_ptr<Child>> kids;
  ASSERT_TRUE(start_steady(s, daemon, kids)) << kids[0]->log();
  Hostile h(fluid_segment(s.session()));
  ASSERT_TRUE(h) << "no fluid data segment";
  daemon->signal(SIGSTOP);
  wait_until_stopped(daemon->pid());
  h.u64(kCapacityAt) = h.u64(kCapacityAt) + (uint64_t{1} << 61);
  h.u64(kCountAt) = uint64_t{1} << 60;
  daemon->signal(SIGCONT);
  const auto rc = daemon->wait_for(5s);
  ASSERT_TRUE(rc.has_value()) << daemon->log();
  EXPECT_EQ(*rc, 2) << daemon->log();
  EXPECT_NE(daemon->log().find("participant 'water': data segment"), std::string::npos) << daemon->log();
  EXPECT_NE(daemon->log().find("field 'capacity'"), std::string::npos) << daemon->log();
  expect_clean_abort(s, *daemon, kids, "field 'capacity'", 3s);
}

// The participant's side: corrections() re-read the header's capacity and corrections unchecked. This test
// is the daemon (in process), so the header can be written after scatter() and before the fluid reads it.
TEST(FaultShm, a_participant_checks_its_header_before_it_reads_corrections) {
  Watchdog dog(60s, "participant header");
  Session s("shm", "corrections");
  auto link = transport::make_coupler_link(s.uri(), {});
  auto water = s.participant({"water", "sph", "fluid", {"--points", "100"}});
  link->accept({"water"}, {10, 0.0, kDt});
  link->begin_window({0, 0.0, kDt});
  link->gather(0);  // the fluid published window 0 and waits for its corrections
  water->signal(SIGSTOP);
  wait_until_stopped(water->pid());
  link->scatter(0, {});
  Hostile h(fluid_segment(s.session()));
  ASSERT_TRUE(h);
  h.u64(kCapacityAt) = h.u64(kCapacityAt) + (uint64_t{1} << 61);
  h.u64(kCorrectionsAt) = uint64_t{1} << 60;
  water->signal(SIGCONT);
  const auto rc = water->wait_for(5s);
  ASSERT_TRUE(rc.has_value()) << water->log();
  EXPECT_EQ(*rc, 2) << water->log();
  EXPECT_NE(water->log().find("participant 'water': data segment"), std::string::npos) << water->log();
  EXPECT_NE(water->log().find("field 'capacity'"), std::string::npos) << water->log();
  link->finish("test over");
  link.reset();
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// A truncated segment made every process that touched it die of SIGBUS, leaving every segment behind.
TEST(FaultShm, a_data_segment_truncated_mid_run_ends_the_session_without_sigbus) {
  Watchdog dog(60s, "truncate");
  Session s("shm", "truncate");
  std::unique_ptr<Child> daemon;
  std::vector<std::unique_ptr<Child>> kids;
  ASSERT_TRUE(start_steady(s, daemon, kids)) << kids[0]->log();
  const std::string seg = fluid_segment(s.session());
  ASSERT_FALSE(seg.empty());
  ASSERT_EQ(truncate(("/dev/shm/" + seg).c_str(), 4096), 0);
  expect_clean_abort(s, *daemon, kids, "field 'bytes'", 5s);
}

// Garbage in the control segment's counters always looked "done": the participants spun forever.
TEST(FaultShm, random_bytes_in_the_control_segment_end_every_process_within_5s) {
  Watchdog dog(60s, "random control");
  Session s("shm", "random");
  std::unique_ptr<Child> daemon;
  std::vector<std::unique_ptr<Child>> kids;
  ASSERT_TRUE(start_steady(s, daemon, kids)) << kids[0]->log();
  {
    Hostile control("drench." + s.session());
    ASSERT_TRUE(control);
    control.fill_random(17);
  }
  for (Child* c : {daemon.get(), kids[0].get(), kids[1].get(), kids[2].get()}) {
    const auto rc = c->wait_for(5s);
    ASSERT_TRUE(rc.has_value()) << "still running 5 s after the control segment was overwritten:\n"
                                << c->log();
    EXPECT_TRUE(*rc == 2 || *rc == 3) << "exit " << *rc << ":\n" << c->log();
    if (*rc == 2) {
      EXPECT_NE(c->log().find("field '"), std::string::npos) << c->log();
    }
  }
  EXPECT_TRUE(leftover_segments(s.session()).empty());
}

// drench-coupler on DDS ran on to the join timeout or the last window after SIGTERM / SIGINT.
TEST(FaultDds, sigterm_and_sigint_end_a_dds_coupler_within_half_a_second_with_exit_4) {
  Watchdog dog(60s, "dds sigterm");
  for (int sig : {SIGTERM, SIGINT}) {
    Session s("dds", sig == SIGTERM ? "ddsterm" : "ddsint");
    const auto peers = three_steady_peers();
    const fs::path scene = s.scene(peers, 3000);
    // While it waits for participants that never come, then in the middle of the windows.
    auto waiting = s.daemon(scene);
    std::this_thread::sleep_for(500ms);
    auto t = std::chrono::steady_clock::now();
    waiting->signal(sig);
    auto rc = waiting->wait_for(2s);
    ASSERT_TRUE(rc.has_value()) << waiting->log();
    EXPECT_EQ(*rc, 4) << waiting->log();
    EXPECT_LT(std::chrono::steady_clock::now() - t, 500ms) << "while joining, signal " << sig;
    auto daemon = s.daemon(scene);
    std::vector<std::unique_ptr<Child>> kids;
    for (const Peer& p : peers) kids.push_back(s.participant(p));
    ASSERT_TRUE(kids[0]->wait_for_log("window 5\n", 30s)) << kids[0]->log();
    t = std::chrono::steady_clock::now();
    daemon->signal(sig);
    rc = daemon->wait_for(2s);
    ASSERT_TRUE(rc.has_value()) << daemon->log();
    const auto took = std::chrono::steady_clock::now() - t;
    std::printf("dds coupler, signal %d mid-run: exit %d after %.3f s\n", sig, *rc,
                std::chrono::duration<double>(took).count());
    EXPECT_EQ(*rc, 4) << daemon->log();
    EXPECT_LT(took, 500ms) << "mid-run, signal " << sig;
    for (auto& k : kids) {
      const auto r = k->wait_for(3s);
      ASSERT_TRUE(r.has_value()) << k->log();
      EXPECT_EQ(*r, 3) << k->log();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Transports, Runtime, ::testing::Values("shm", "dds"));
INSTANTIATE_TEST_SUITE_P(Transports, Fault, ::testing::Values("shm", "dds"));

}  // namespace
}  // namespace drench::test
