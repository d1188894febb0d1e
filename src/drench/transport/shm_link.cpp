// shm://SESSION: the session over POSIX shared memory (Boost.Interprocess).
//
// Segments (all 0600, under /dev/shm):
//   drench.SESSION             control block, created by the daemon: header, window announcements,
//                              the daemon's heartbeat and one slot per participant
//   drench.SESSION.sN.gG       participant slot N's data (generation G): x0, x1, w, triangles written by
//                              the participant, corrections written by the daemon
// Every field that two processes touch is a lock-free atomic (static_asserts below) with one writer; no
// mutex exists, so a process that dies can never leave a lock held. Waits spin briefly, then sleep on a
// futex in the shared page with a short timeout, checking the peer's pid and heartbeat between sleeps.
#include <dirent.h>
#include <sched.h>
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <boost/interprocess/mapped_region.hpp>
#include <boost/interprocess/shared_memory_object.hpp>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <ctime>
#include <optional>
#include <thread>

#include "drench/transport/link.hpp"

namespace drench::transport {
namespace {

namespace bip = boost::interprocess;

constexpr uint64_t kControlMagic = 0x31434e4552443a43ull;  // "C:DRENC1"
constexpr uint64_t kDataMagic = 0x31444e4552443a44ull;     // "D:DREND1"
constexpr int kMaxSlots = 16;
constexpr auto kBeatInterval = std::chrono::milliseconds(100);
constexpr auto kSpin = std::chrono::microseconds(50);
constexpr auto kCheckEvery = std::chrono::milliseconds(5);
const char* const kDaemon = "drench-coupler";

static_assert(std::atomic<uint32_t>::is_always_lock_free);
static_assert(std::atomic<uint64_t>::is_always_lock_free);
static_assert(std::atomic<int64_t>::is_always_lock_free);
static_assert(sizeof(std::atomic<uint32_t>) == 4, "futex words must be plain 32-bit integers");

enum SlotState : uint32_t { kFree = 0, kClaimed, kDeclared, kAccepted, kRefused, kLeft };
enum SessionState : uint32_t { kJoining = 0, kRunning, kFinished, kAborted };

int64_t now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);  // one clock for every process on the host
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Slot {
  std::atomic<uint32_t> state;
  std::atomic<uint32_t> bell;  // the daemon rings the participant
  std::atomic<int32_t> pid;
  std::atomic<int64_t> beat_ns;
  std::atomic<uint64_t> generation;  // of the data segment
  std::atomic<uint64_t> published;   // states published since joining (one per window and repeat)
  std::atomic<uint64_t> corrected;   // the `published` count whose corrections are in the data segment
  char name[kMaxNameLength + 1];
  char message[256];  // the daemon's refusal, or the participant's reason for leaving
};

struct Control {
  uint64_t magic;
  uint32_t version;
  uint32_t slots;
  std::atomic<int32_t> daemon_pid;
  std::atomic<int64_t> daemon_beat_ns;
  std::atomic<uint32_t> session_state;
  std::atomic<uint32_t> daemon_bell;  // participants ring the daemon
  std::atomic<uint32_t> window_bell;  // the daemon rings every participant
  std::atomic<uint64_t> window_seq;   // index + 1 of the announced window
  double t, dt;                       // of the announced window (written before window_seq)
  uint64_t windows;                   // Welcome
  double t0, dt0;
  char message[256];  // why the session was aborted
  Slot slot[kMaxSlots];
};

struct DataHeader {
  uint64_t magic;
  uint32_t protocol_version;
  uint32_t role;
  uint64_t capacity;  // points the arrays hold
  uint64_t declared_points;
  uint64_t triangles;
  uint64_t count;   // points in the published window
  uint64_t window;  // index of the published window
  uint64_t corrections;
  uint64_t flags;   // bit 0: the participant repeats windows (Declaration::repeats)
  uint64_t repeat;  // with the corrections: the repeat the daemon asks for (0: none)
  uint64_t bytes;   // size of the whole segment
};

struct DataLayout {
  size_t x0, x1, w, tri, corr, bytes;
  DataLayout(uint64_t capacity, uint64_t triangles) {
    x0 = sizeof(DataHeader);
    x1 = x0 + 24 * capacity;
    w = x1 + 24 * capacity;
    tri = w + 8 * capacity;
    corr = (tri + 12 * triangles + 31) / 32 * 32;
    bytes = corr + sizeof(WireCorrection) * max_corrections(capacity);
  }
};

std::string control_name(const std::string& session) { return "drench." + session; }
std::string data_name(const std::string& session, int slot, uint64_t gen) {
  return "drench." + session + ".s" + std::to_string(slot) + ".g" + std::to_string(gen);
}

void futex_wait(std::atomic<uint32_t>& word, uint32_t expected, std::chrono::microseconds timeout) {
  timespec ts{static_cast<time_t>(timeout.count() / 1'000'000), static_cast<long>(timeout.count() % 1'000'000) * 1000};
  syscall(SYS_futex, reinterpret_cast<uint32_t*>(&word), FUTEX_WAIT, expected, &ts, nullptr, 0);
}
void ring(std::atomic<uint32_t>& word) {
  word.fetch_add(1, std::memory_order_release);
  syscall(SYS_futex, reinterpret_cast<uint32_t*>(&word), FUTEX_WAKE, INT32_MAX, nullptr, nullptr, 0);
}

// True when `pid` no longer runs: gone, or a zombie its parent has not reaped yet.
bool process_gone(int32_t pid) {
  if (pid <= 0) return false;
  if (kill(pid, 0) == -1) return errno == ESRCH;
  char path[64];
  std::snprintf(path, sizeof path, "/proc/%d/stat", pid);
  FILE* f = std::fopen(path, "r");
  if (!f) return true;
  char state = 0;
  const int got = std::fscanf(f, "%*d (%*[^)]) %c", &state);
  std::fclose(f);
  return got == 1 && (state == 'Z' || state == 'X');
}

// Why a peer counts as dead ("" while it lives): its process is gone, or its heartbeat stopped.
std::string peer_failure(const std::atomic<int32_t>& pid, const std::atomic<int64_t>& beat,
                         std::chrono::milliseconds limit) {
  const int32_t p = pid.load(std::memory_order_acquire);
  if (process_gone(p)) return "(pid " + std::to_string(p) + ") died";
  const int64_t age = now_ns() - beat.load(std::memory_order_acquire);
  if (age > std::chrono::nanoseconds(limit).count())
    return "(pid " + std::to_string(p) + ") stopped answering: no heartbeat for " + std::to_string(age / 1'000'000) +
           " ms";
  return {};
}
bool peer_dead(const std::atomic<int32_t>& pid, const std::atomic<int64_t>& beat, std::chrono::milliseconds limit) {
  return !peer_failure(pid, beat, limit).empty();
}

// Waits until done() holds. Between sleeps on `bell`, check() may throw (a dead peer, an aborted
// session); past `limit` a timeout names `peer`.
template <class Done, class Check>
void wait_until(std::atomic<uint32_t>& bell, Done done, Check check, std::chrono::milliseconds limit,
                const std::string& peer, const std::string& what, const volatile std::sig_atomic_t* cancel) {
  // Spin for a few tens of microseconds first: an answer that comes that fast is not worth a sleep and a
  // wake-up (each costs the scheduler's latency), one that takes longer is.
  // Yielding while spinning lets a peer that shares this core (2 cores, several processes) run at once.
  const auto start = Clock::now();
  for (int spin = 0;; ++spin) {
    if (done()) return;
    if (spin < 256) {
      __builtin_ia32_pause();
    } else {
      sched_yield();
      if (Clock::now() - start > kSpin) break;
    }
  }
  // The peer checks read /proc (tens of microseconds): every few milliseconds, not on every wake-up.
  auto next_check = start + kCheckEvery;
  for (;;) {
    const uint32_t seen = bell.load(std::memory_order_acquire);
    if (done()) return;
    const auto now = Clock::now();
    if (now >= next_check) {
      check();
      if (cancel && *cancel)
        throw TransportError(TransportError::Kind::aborted, {},
                             "interrupted while waiting for " + peer + " (" + what + ")");
      if (now - start > limit)
        throw TransportError(TransportError::Kind::timeout, peer,
                             (peer == kDaemon ? peer : "participant '" + peer + "'") + " did not answer within " +
                                 std::to_string(limit.count()) + " ms (" + what + ")");
      next_check = now + kCheckEvery;
    }
    futex_wait(bell, seen, std::chrono::duration_cast<std::chrono::microseconds>(kCheckEvery));
  }
}

void copy_name(char* dst, size_t n, const std::string& s) {
  std::memset(dst, 0, n);
  std::memcpy(dst, s.data(), std::min(s.size(), n - 1));
}
std::string read_name(const char* src, size_t n) { return std::string(src, strnlen(src, n)); }

// Removes the session's control segment and every data segment of it.
void remove_session_segments(const std::string& session) {
  bip::shared_memory_object::remove(control_name(session).c_str());
  const std::string prefix = control_name(session) + ".";
  if (DIR* dir = opendir("/dev/shm")) {
    while (dirent* e = readdir(dir)) {
      const std::string name = e->d_name;
      if (name.rfind(prefix, 0) == 0) bip::shared_memory_object::remove(name.c_str());
    }
    closedir(dir);
  }
}

// A mapped segment, created or opened.
struct Segment {
  std::string name;
  bip::mapped_region region;
  void* base() const { return region.get_address(); }
  size_t size() const { return region.get_size(); }

  static Segment create(const std::string& name, size_t bytes) {
    bip::permissions perm(0600);
    bip::shared_memory_object shm(bip::create_only, name.c_str(), bip::read_write, perm);
    shm.truncate(static_cast<bip::offset_t>(bytes));
    Segment s{name, bip::mapped_region(shm, bip::read_write)};
    std::memset(s.base(), 0, bytes);
    return s;
  }
  static std::optional<Segment> open(const std::string& name) {
    try {
      bip::shared_memory_object shm(bip::open_only, name.c_str(), bip::read_write);
      bip::offset_t size = 0;
      if (!shm.get_size(size) || size == 0) return std::nullopt;
      return Segment{name, bip::mapped_region(shm, bip::read_write)};
    } catch (const bip::interprocess_exception&) {
      return std::nullopt;
    }
  }
};

// Bumps a heartbeat every kBeatInterval until stopped.
class Heartbeat {
 public:
  explicit Heartbeat(std::atomic<int64_t>& beat) : beat_(beat), thread_([this] { run(); }) {}
  ~Heartbeat() {
    stop_.store(true);
    thread_.join();
  }

 private:
  void run() {
    while (!stop_.load()) {
      beat_.store(now_ns(), std::memory_order_release);
      std::this_thread::sleep_for(kBeatInterval);
    }
  }
  std::atomic<int64_t>& beat_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

DataHeader* header_of(const Segment& s) { return static_cast<DataHeader*>(s.base()); }
template <class T>
T* at(const Segment& s, size_t offset) {
  return reinterpret_cast<T*>(static_cast<char*>(s.base()) + offset);
}

// ---------------------------------------------------------------------------------------------------
class ShmParticipant final : public ParticipantLink {
 public:
  ShmParticipant(const Uri& uri, const Deadlines& d) : session_(uri.session), limits_(d) {}
  ~ShmParticipant() override {
    if (slot_ >= 0) leave("participant link destroyed");
  }

  Welcome join(const Declaration& d) override {
    decl_ = d;
    const std::string who = "participant '" + d.name + "'";
    if (!valid_name(d.name))
      throw TransportError(TransportError::Kind::bad_input, {},
                           who + ": field 'name' must be 1-47 of [A-Za-z0-9_-]");
    // The daemon may start after us: wait for its control segment.
    const auto start = Clock::now();
    for (;;) {
      if (auto s = Segment::open(control_name(session_)); s && s->size() >= sizeof(Control)) {
        auto* c = static_cast<Control*>(s->base());
        if (c->magic == kControlMagic && !peer_dead(c->daemon_pid, c->daemon_beat_ns, limits_.heartbeat) &&
            c->session_state.load() == kJoining) {
          control_seg_ = std::move(*s);
          break;
        }
      }
      if (Clock::now() - start > limits_.join)
        throw TransportError(TransportError::Kind::timeout, kDaemon,
                             who + ": no drench-coupler for session '" + session_ + "' within " +
                                 std::to_string(limits_.join.count()) + " ms");
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    control_ = static_cast<Control*>(control_seg_.base());
    if (control_->version != kProtocolVersion)
      throw TransportError(TransportError::Kind::refused, kDaemon,
                           who + ": drench-coupler speaks shared-memory protocol " +
                               std::to_string(control_->version) + ", this participant " +
                               std::to_string(kProtocolVersion));
    // Claim a free slot.
    for (int i = 0; i < kMaxSlots && slot_ < 0; ++i) {
      uint32_t expected = kFree;
      if (control_->slot[i].state.compare_exchange_strong(expected, kClaimed)) slot_ = i;
    }
    if (slot_ < 0)
      throw TransportError(TransportError::Kind::refused, kDaemon,
                           who + ": session '" + session_ + "' has no free participant slot");
    Slot& s = control_->slot[slot_];
    s.pid.store(getpid());
    s.beat_ns.store(now_ns());
    s.published.store(0);
    s.corrected.store(0);
    s.generation.store(0);
    copy_name(s.name, sizeof s.name, d.name);
    copy_name(s.message, sizeof s.message, "");
    heartbeat_.emplace(s.beat_ns);
    map_generation(std::max<uint64_t>(d.points, 1), 0);
    s.state.store(kDeclared, std::memory_order_release);
    ring(control_->daemon_bell);
    wait_until(
        s.bell, [&] { return s.state.load(std::memory_order_acquire) != kDeclared; }, [&] { check_daemon(); },
        limits_.join, kDaemon, "accepting " + who, limits_.cancel);
    if (s.state.load() == kRefused) {
      const std::string why = read_name(s.message, sizeof s.message);
      release_slot();
      throw TransportError(TransportError::Kind::refused, kDaemon, why);
    }
    return Welcome{control_->windows, control_->t0, control_->dt0};
  }

  std::optional<WindowInfo> next_window() override {
    const uint64_t want = window_ + 1;
    wait_until(
        control_->window_bell,
        [&] {
          return control_->window_seq.load(std::memory_order_acquire) >= want ||
                 control_->session_state.load(std::memory_order_acquire) >= kFinished;
        },
        [&] { check_daemon(); }, limits_.window, kDaemon, "announcing window " + std::to_string(window_), limits_.cancel);
    if (control_->window_seq.load(std::memory_order_acquire) >= want) {
      window_ = want;
      return WindowInfo{window_ - 1, control_->t, control_->dt};
    }
    check_daemon();  // aborted: throws with the daemon's message
    return std::nullopt;
  }

  StateBuffers state(uint64_t n) override {
    if (n > header_of(data_)->capacity) map_generation(std::max<uint64_t>(n, 2 * header_of(data_)->capacity), gen_ + 1);
    count_ = n;
    const DataLayout l(header_of(data_)->capacity, decl_.triangles.size());
    return StateBuffers{{at<double>(data_, l.x0), 3 * n}, {at<double>(data_, l.x1), 3 * n}, {at<double>(data_, l.w), n}};
  }

  void publish() override {
    DataHeader* h = header_of(data_);
    h->count = count_;
    h->window = window_ - 1;
    Slot& s = control_->slot[slot_];
    s.published.store(++published_, std::memory_order_release);
    ring(control_->daemon_bell);
  }

  std::span<const WireCorrection> corrections() override {
    Slot& s = control_->slot[slot_];
    wait_until(
        s.bell, [&] { return s.corrected.load(std::memory_order_acquire) >= published_; }, [&] { check_daemon(); },
        limits_.window, kDaemon, "corrections of window " + std::to_string(window_ - 1), limits_.cancel);
    const DataHeader* h = header_of(data_);
    repeat_ = decl_.repeats ? static_cast<uint32_t>(std::min<uint64_t>(h->repeat, UINT32_MAX)) : 0;
    const DataLayout l(h->capacity, decl_.triangles.size());
    return {at<const WireCorrection>(data_, l.corr), std::min<uint64_t>(h->corrections, max_corrections(h->capacity))};
  }

  uint32_t repeat() const override { return repeat_; }

  void leave(const std::string& error) override {
    if (slot_ < 0) return;
    Slot& s = control_->slot[slot_];
    copy_name(s.message, sizeof s.message, error);
    s.state.store(kLeft, std::memory_order_release);
    ring(control_->daemon_bell);
    heartbeat_.reset();
    bip::shared_memory_object::remove(data_.name.c_str());
    // A daemon that died cannot remove its control block: the last one out does.
    if (peer_dead(control_->daemon_pid, control_->daemon_beat_ns, limits_.heartbeat))
      remove_session_segments(session_);
    slot_ = -1;
  }

 private:
  void map_generation(uint64_t capacity, uint64_t gen) {
    const DataLayout l(capacity, decl_.triangles.size());
    const std::string name = data_name(session_, slot_, gen);
    bip::shared_memory_object::remove(name.c_str());  // a stale one of a dead process
    Segment seg = Segment::create(name, l.bytes);
    DataHeader* h = header_of(seg);
    h->magic = kDataMagic;
    h->protocol_version = decl_.protocol_version;
    h->role = static_cast<uint32_t>(decl_.role);
    h->capacity = capacity;
    h->declared_points = decl_.points;
    h->flags = decl_.repeats ? 1 : 0;
    h->triangles = decl_.triangles.size();
    h->bytes = l.bytes;
    if (!decl_.triangles.empty())
      std::memcpy(at<char>(seg, l.tri), decl_.triangles.data(), 12 * decl_.triangles.size());
    if (!data_.name.empty()) bip::shared_memory_object::remove(data_.name.c_str());
    data_ = std::move(seg);
    gen_ = gen;
    control_->slot[slot_].generation.store(gen, std::memory_order_release);
  }

  void check_daemon() {
    const uint32_t st = control_->session_state.load(std::memory_order_acquire);
    if (st == kAborted)
      throw TransportError(TransportError::Kind::aborted, kDaemon,
                           "drench-coupler aborted the session: " + read_name(control_->message, sizeof control_->message));
    if (const std::string why = peer_failure(control_->daemon_pid, control_->daemon_beat_ns, limits_.heartbeat);
        !why.empty())
      throw TransportError(TransportError::Kind::peer_died, kDaemon, "drench-coupler " + why);
  }

  void release_slot() {
    heartbeat_.reset();
    bip::shared_memory_object::remove(data_.name.c_str());
    control_->slot[slot_].state.store(kFree, std::memory_order_release);
    slot_ = -1;
  }

  std::string session_;
  Deadlines limits_;
  Declaration decl_;
  Segment control_seg_, data_;
  Control* control_ = nullptr;
  int slot_ = -1;
  uint64_t gen_ = 0, window_ = 0, count_ = 0, published_ = 0;
  uint32_t repeat_ = 0;
  std::optional<Heartbeat> heartbeat_;
};

// ---------------------------------------------------------------------------------------------------
class ShmCoupler final : public CouplerLink {
 public:
  ShmCoupler(const Uri& uri, const Deadlines& d) : session_(uri.session), limits_(d) {
    const std::string name = control_name(session_);
    if (auto old = Segment::open(name); old && old->size() >= sizeof(Control)) {
      auto* c = static_cast<Control*>(old->base());
      if (c->magic == kControlMagic && !peer_dead(c->daemon_pid, c->daemon_beat_ns, limits_.heartbeat))
        throw TransportError(TransportError::Kind::refused, kDaemon,
                             "session '" + session_ + "' is in use by drench-coupler pid " +
                                 std::to_string(c->daemon_pid.load()));
    }
    remove_session_segments(session_);  // reclaim what a dead session left behind
    control_seg_ = Segment::create(name, sizeof(Control));
    control_ = new (control_seg_.base()) Control{};
    control_->daemon_pid.store(getpid());
    control_->daemon_beat_ns.store(now_ns());
    heartbeat_.emplace(control_->daemon_beat_ns);
    control_->version = kProtocolVersion;
    control_->slots = kMaxSlots;
    std::atomic_thread_fence(std::memory_order_release);
    control_->magic = kControlMagic;
  }
  ~ShmCoupler() override {
    if (!finished_) finish("drench-coupler stopped");
  }

  std::vector<Member> accept(const std::vector<std::string>& expected, const Welcome& w) override {
    control_->windows = w.windows;
    control_->t0 = w.t0;
    control_->dt0 = w.dt;
    members_.clear();
    members_.resize(expected.size());
    std::vector<Member> out(expected.size());
    size_t accepted = 0;
    const auto start = Clock::now();
    while (accepted < expected.size()) {
      const uint32_t seen = control_->daemon_bell.load(std::memory_order_acquire);
      for (int i = 0; i < kMaxSlots; ++i) {
        Slot& s = control_->slot[i];
        if (s.state.load(std::memory_order_acquire) != kDeclared) continue;
        Declaration d;
        const std::string why = read_declaration(i, d);
        size_t index = expected.size();
        std::string refusal = why;
        if (refusal.empty()) {
          index = std::find(expected.begin(), expected.end(), d.name) - expected.begin();
          if (index == expected.size())
            refusal = "participant '" + d.name + "': field 'name': the scene has no participant of that name";
          else if (members_[index].slot >= 0)
            refusal = "participant '" + d.name + "': field 'name': a participant of that name already joined (pid " +
                      std::to_string(members_[index].pid) + ")";
        }
        if (!refusal.empty()) {
          copy_name(s.message, sizeof s.message, refusal);
          s.state.store(kRefused, std::memory_order_release);
          ring(s.bell);
          refusals_.push_back(refusal);
          continue;
        }
        members_[index].slot = i;
        members_[index].pid = s.pid.load();
        members_[index].name = d.name;
        members_[index].triangles = d.triangles.size();
        out[index] = Member{d, members_[index].pid};
        s.state.store(kAccepted, std::memory_order_release);
        ring(s.bell);
        ++accepted;
      }
      for (const MemberState& m : members_)
        if (m.slot >= 0) check_member(m);
      if (limits_.cancel && *limits_.cancel)
        throw TransportError(TransportError::Kind::aborted, {}, "interrupted while waiting for participants");
      if (accepted == expected.size()) break;
      if (Clock::now() - start > limits_.join) {
        std::string missing;
        for (size_t i = 0; i < expected.size(); ++i)
          if (members_[i].slot < 0) missing += (missing.empty() ? "" : ", ") + expected[i];
        throw TransportError(TransportError::Kind::timeout, missing,
                             "participants did not join within " + std::to_string(limits_.join.count()) +
                                 " ms: " + missing);
      }
      futex_wait(control_->daemon_bell, seen, std::chrono::microseconds(20'000));
    }
    control_->session_state.store(kRunning, std::memory_order_release);
    return out;
  }

  void begin_window(const WindowInfo& w) override {
    control_->t = w.t;
    control_->dt = w.dt;
    window_ = w.index + 1;
    control_->window_seq.store(window_, std::memory_order_release);
    ring(control_->window_bell);
  }

  StateView gather(size_t i) override {
    MemberState& m = members_.at(i);
    Slot& s = control_->slot[m.slot];
    wait_until(
        control_->daemon_bell, [&] { return s.published.load(std::memory_order_acquire) > m.answered; },
        [&] { check_member(m); }, limits_.window, m.name, "state of window " + std::to_string(window_ - 1), limits_.cancel);
    m.gathered = s.published.load(std::memory_order_acquire);
    const uint64_t gen = s.generation.load(std::memory_order_acquire);
    if (!m.data || gen != m.generation) {
      m.data = Segment::open(data_name(session_, m.slot, gen));
      m.generation = gen;
      if (!m.data) bad(m, "its data segment generation " + std::to_string(gen) + " does not exist");
    }
    const DataHeader* h = header_of(*m.data);
    if (m.data->size() < sizeof(DataHeader) || h->magic != kDataMagic) bad(m, "field 'header': not a drench segment");
    const DataLayout l(h->capacity, h->triangles);
    if (h->triangles != m.triangles || l.bytes > m.data->size())
      bad(m, "field 'capacity': the segment is smaller than its header says");
    if (h->count > h->capacity)
      bad(m, "field 'count' is " + std::to_string(h->count) + ", more than the capacity " + std::to_string(h->capacity));
    const uint64_t n = h->count;
    return StateView{h->window,
                     {at<const double>(*m.data, l.x0), 3 * n},
                     {at<const double>(*m.data, l.x1), 3 * n},
                     {at<const double>(*m.data, l.w), n}};
  }

  void scatter(size_t i, std::span<const WireCorrection> c, uint32_t repeat) override {
    MemberState& m = members_.at(i);
    DataHeader* h = header_of(*m.data);
    const DataLayout l(h->capacity, h->triangles);
    if (c.size() > max_corrections(h->capacity)) bad(m, "more corrections than the segment holds");
    std::memcpy(at<WireCorrection>(*m.data, l.corr), c.data(), c.size_bytes());
    h->corrections = c.size();
    h->repeat = repeat;
    Slot& s = control_->slot[m.slot];
    m.answered = m.gathered;
    s.corrected.store(m.answered, std::memory_order_release);
    ring(s.bell);
  }

  void finish(const std::string& error) override {
    if (finished_) return;
    finished_ = true;
    copy_name(control_->message, sizeof control_->message, error);
    control_->session_state.store(error.empty() ? kFinished : kAborted, std::memory_order_release);
    ring(control_->window_bell);
    for (int i = 0; i < kMaxSlots; ++i) ring(control_->slot[i].bell);
    // Give live participants a moment to see the end and leave; they remove their own segments.
    const auto start = Clock::now();
    for (;;) {
      bool waiting = false;
      for (const MemberState& m : members_) {
        if (m.slot < 0) continue;
        const Slot& s = control_->slot[m.slot];
        if (s.state.load() == kAccepted && !peer_dead(s.pid, s.beat_ns, limits_.heartbeat)) waiting = true;
      }
      if (!waiting || Clock::now() - start > std::chrono::milliseconds(500)) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    heartbeat_.reset();
    for (MemberState& m : members_) m.data.reset();
    remove_session_segments(session_);
  }

 private:
  struct MemberState {
    int slot = -1;
    int pid = 0;
    std::string name;
    uint64_t triangles = 0;
    uint64_t generation = 0;
    uint64_t gathered = 0, answered = 0;  // the slot's `published` count last gathered / answered
    std::optional<Segment> data;
  };

  // Reads slot i's declaration from its data segment; returns why it is unusable, or "".
  std::string read_declaration(int i, Declaration& d) {
    Slot& s = control_->slot[i];
    d.name = read_name(s.name, sizeof s.name);
    const std::string who = "participant '" + d.name + "': ";
    auto seg = Segment::open(data_name(session_, i, s.generation.load()));
    if (!seg || seg->size() < sizeof(DataHeader)) return who + "field 'segment': its data segment is missing";
    const DataHeader* h = header_of(*seg);
    if (h->magic != kDataMagic) return who + "field 'magic': not a drench data segment";
    d.protocol_version = h->protocol_version;
    d.role = static_cast<Role>(h->role);
    d.points = h->declared_points;
    d.repeats = (h->flags & 1) != 0;
    if (h->capacity > (uint64_t(1) << 34) || h->triangles > (uint64_t(1) << 34))
      return who + "field 'capacity': implausible size";
    const DataLayout l(h->capacity, h->triangles);
    if (l.bytes > seg->size()) return who + "field 'triangles': the segment is smaller than its header says";
    d.triangles.resize(h->triangles);
    if (h->triangles) std::memcpy(d.triangles.data(), at<const char>(*seg, l.tri), 12 * h->triangles);
    return check_declaration(d);
  }

  void check_member(const MemberState& m) {
    const Slot& s = control_->slot[m.slot];
    if (s.state.load(std::memory_order_acquire) == kLeft) {
      const std::string why = read_name(s.message, sizeof s.message);
      throw TransportError(TransportError::Kind::peer_died, m.name,
                           "participant '" + m.name + "' left the session" + (why.empty() ? "" : ": " + why));
    }
    if (const std::string why = peer_failure(s.pid, s.beat_ns, limits_.heartbeat); !why.empty())
      throw TransportError(TransportError::Kind::peer_died, m.name, "participant '" + m.name + "' " + why);
  }

  [[noreturn]] void bad(const MemberState& m, const std::string& why) {
    throw TransportError(TransportError::Kind::bad_input, m.name, "participant '" + m.name + "': " + why);
  }

  std::string session_;
  Deadlines limits_;
  Segment control_seg_;
  Control* control_ = nullptr;
  std::optional<Heartbeat> heartbeat_;
  std::vector<MemberState> members_;
  std::vector<std::string> refusals_;
  uint64_t window_ = 0;
  bool finished_ = false;
};

}  // namespace

std::unique_ptr<ParticipantLink> make_shm_participant_link(const Uri& uri, const Deadlines& d) {
  return std::make_unique<ShmParticipant>(uri, d);
}
std::unique_ptr<CouplerLink> make_shm_coupler_link(const Uri& uri, const Deadlines& d) {
  return std::make_unique<ShmCoupler>(uri, d);
}

}  // namespace drench::transport
