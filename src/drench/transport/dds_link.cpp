// dds://DOMAIN/SESSION: the links of link.hpp over the Eclipse Cyclone DDS C API (0.10), types from
// idl/drench.idl.
//
// Session layout. Every topic name starts with drench_<session>_ (names escaped: '_' -> "__",
// '-' -> "_d", so distinct sessions and participants never share a topic), on DDS domain DOMAIN:
//   declaration               participant -> daemon  keyed by a random per-link token; transient-local,
//                                                    repeated every kRedeclare until answered
//   verdict                   daemon -> participant  keyed by that token (accepted + Welcome, or why not);
//                                                    transient-local, repeated for a repeated token
//   window_<participant>      daemon -> participant  one sample per window, then finished/aborted
//   state_<participant>       participant -> daemon  x0, x1, inv_mass of one window (or "leaving")
//   corrections_<participant> daemon -> participant  the sparse corrections of one window
// A participant opens its three own topics only once accepted, so a refused duplicate never touches the
// accepted one's; accept() returns only when every member's topics are matched both ways.
//
// QoS: reliable everywhere. The per-participant topics are volatile KEEP_ALL: Cyclone delivers to a
// reader everything a reliable KEEP_ALL writer writes after it lists that reader as matched, and nothing
// is written before accept()/join() saw the match. (Transient-local KEEP_LAST 1 lost the first window's
// sample about once in 30 sessions on a loaded machine, hence volatile KEEP_ALL and the repeated
// declaration.) Writers (and the DDS participant, a Cyclone extension) use automatic liveliness with
// lease Deadlines::heartbeat: a process killed with SIGKILL stops renewing it, and its peer's reader
// sees the writer's liveliness (alive_count) or the match (current_count) drop within about one lease
// (0.7-1.05 s measured at the default 1 s). A peer that deletes its link (exits) is unmatched at once;
// writers linger until their data is acknowledged, so nothing written before is lost.
//
// Waiting: every blocking call loops over dds_waitset_wait with a slice of at most kSlice. Each pass
// samples the peer's liveliness first, then takes data, and calls the peer dead only if it was gone
// before a pass that found nothing (so a "finished" or a last state written just before the peer
// exited is never mistaken for a death), then checks the deadline.
//
// Samples: doubles travel as IDL doubles (bitwise). The participant's state() buffers are std::vectors
// the DDS sample points into (no copy before serialisation); the daemon's StateView and the participant's
// corrections are spans into loaned DDS samples, returned at scatter() / next_window(). Measured over
// loopback with the project's configuration (2 cores): 1M points (56 MB of state) cross processes in
// 3.2-4.7 s, fragmented into 1344-byte UDP fragments; larger MaxMessageSize/FragmentSize and socket
// buffers bring that to 1.8-2.5 s. No size limit was hit up to 56 MB (sequence lengths are 32-bit).
#include <dds/dds.h>
#include <unistd.h>

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <map>
#include <random>

#include "drench.h"
#include "drench/transport/link.hpp"

namespace drench::transport {
namespace {

using Kind = TransportError::Kind;
using std::chrono::milliseconds;

constexpr const char* kCoupler = "drench-coupler";
constexpr milliseconds kSlice{50};        // longest uninterrupted wait inside a blocking call
constexpr milliseconds kFinishAck{2000};  // finish() waits this long for participants to receive it
constexpr milliseconds kInterruptedAck{200};  // ... and this long when SIGINT / SIGTERM ended the session
constexpr milliseconds kRedeclare{500};   // a participant repeats its declaration until answered

static_assert(sizeof(drench_wire_Correction) == sizeof(WireCorrection));
static_assert(offsetof(drench_wire_Correction, index) == offsetof(WireCorrection, index));
static_assert(offsetof(drench_wire_Correction, kind) == offsetof(WireCorrection, kind));
static_assert(offsetof(drench_wire_Correction, v) == offsetof(WireCorrection, v));
static_assert(sizeof(std::array<int32_t, 3>) == 3 * sizeof(int32_t));

[[noreturn]] void fail(const std::string& what, dds_return_t rc) {
  throw TransportError(Kind::system, "", "dds: " + what + ": " + dds_strretcode(rc));
}
dds_entity_t check(dds_entity_t e, const std::string& what) {
  if (e < 0) fail(what, e);
  return e;
}
void check_rc(dds_return_t rc, const std::string& what) {
  if (rc < 0) fail(what, rc);
}

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '_')
      out += "__";
    else if (c == '-')
      out += "_d";
    else
      out += c;
  }
  return out;
}

std::string ms(milliseconds d) {
  return std::to_string(d.count()) + " ms";
}

class Qos {
 public:
  // Reliable; KEEP_LAST `depth` or, for depth 0, KEEP_ALL; transient-local when a late reader needs the
  // last sample.
  Qos(bool transient_local, int32_t depth, milliseconds max_blocking) : q_(dds_create_qos()) {
    dds_qset_reliability(q_, DDS_RELIABILITY_RELIABLE, DDS_MSECS(max_blocking.count()));
    dds_qset_history(q_, depth == 0 ? DDS_HISTORY_KEEP_ALL : DDS_HISTORY_KEEP_LAST, depth);
    dds_qset_durability(q_, transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
    dds_qset_resource_limits(q_, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  }
  Qos& lease(milliseconds heartbeat) {
    dds_qset_liveliness(q_, DDS_LIVELINESS_AUTOMATIC, DDS_MSECS(heartbeat.count()));
    return *this;
  }
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
  ~Qos() { dds_delete_qos(q_); }
  const dds_qos_t* get() const { return q_; }

 private:
  dds_qos_t* q_;
};

// The DDS entities of one link: the DDS participant owns every other entity (one dds_delete frees all).
class Domain {
 public:
  Domain(const Uri& uri, const Deadlines& d) : prefix_("drench_" + escape(uri.session) + "_"), d_(d) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_liveliness(q, DDS_LIVELINESS_AUTOMATIC, DDS_MSECS(d.heartbeat.count()));
    pp_ = dds_create_participant(static_cast<dds_domainid_t>(uri.domain), q, nullptr);
    dds_delete_qos(q);
    if (pp_ < 0)
      fail("create participant on domain " + std::to_string(uri.domain) +
               " (is CYCLONEDDS_URI a valid configuration whose interface, e.g. lo, is up?)",
           pp_);
  }
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;
  ~Domain() { dds_delete(pp_); }

  dds_entity_t topic(const dds_topic_descriptor_t* desc, const std::string& suffix) {
    return check(dds_create_topic(pp_, desc, (prefix_ + suffix).c_str(), nullptr, nullptr),
                 "create topic " + prefix_ + suffix);
  }
  dds_entity_t writer(dds_entity_t topic, bool transient_local, int32_t depth) {
    Qos q(transient_local, depth, d_.window);
    q.lease(d_.heartbeat);
    return check(dds_create_writer(pp_, topic, q.get(), nullptr), "create writer");
  }
  // A reader whose liveliness and matched status wake `ws`, plus a read condition on any sample.
  dds_entity_t reader(dds_entity_t topic, bool transient_local, int32_t depth, dds_entity_t ws) {
    Qos q(transient_local, depth, d_.window);
    dds_entity_t r = check(dds_create_reader(pp_, topic, q.get(), nullptr), "create reader");
    check_rc(dds_set_status_mask(r, DDS_LIVELINESS_CHANGED_STATUS | DDS_SUBSCRIPTION_MATCHED_STATUS),
             "set status mask");
    check_rc(dds_waitset_attach(ws, r, 0), "attach reader");
    dds_entity_t rc = check(dds_create_readcondition(r, DDS_ANY_STATE), "create read condition");
    check_rc(dds_waitset_attach(ws, rc, 0), "attach read condition");
    return r;
  }
  dds_entity_t waitset() { return check(dds_create_waitset(pp_), "create waitset"); }

  const Deadlines& deadlines() const { return d_; }

 private:
  std::string prefix_;
  Deadlines d_;
  dds_entity_t pp_;
};

bool cancelled(const Deadlines& d) {
  return d.cancel && *d.cancel;
}

// Waits on `ws` until `deadline` or for one slice, whichever is first. Returns false once past deadline;
// throws `aborted` once d.cancel is raised (SIGINT / SIGTERM end a DDS session within a slice).
bool wait_slice(dds_entity_t ws, Clock::time_point deadline, const Deadlines& d) {
  if (cancelled(d)) throw TransportError(Kind::aborted, {}, "interrupted (SIGINT / SIGTERM)");
  auto now = Clock::now();
  if (now >= deadline) return false;
  auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline - now);
  auto slice = std::min<std::chrono::nanoseconds>(left, kSlice);
  dds_waitset_wait(ws, nullptr, 0, slice.count());
  return true;
}

// Whether the writers a reader is matched with are gone, once they have been seen alive.
class PeerWatch {
 public:
  PeerWatch() = default;
  explicit PeerWatch(dds_entity_t reader) : reader_(reader) {}
  bool alive_now() {
    dds_liveliness_changed_status_t l{};
    dds_subscription_matched_status_t m{};
    dds_get_liveliness_changed_status(reader_, &l);
    dds_get_subscription_matched_status(reader_, &m);
    return l.alive_count > 0 && m.current_count > 0;
  }
  // True when the peer was seen alive and is no longer.
  bool died() {
    bool alive = alive_now();
    if (alive) seen_ = true;
    return seen_ && !alive;
  }
  bool seen() {
    died();
    return seen_;
  }

 private:
  dds_entity_t reader_ = 0;
  bool seen_ = false;
};

uint32_t publication_matches(dds_entity_t writer) {
  dds_publication_matched_status_t m{};
  dds_get_publication_matched_status(writer, &m);
  return m.current_count;
}

// One loaned sample of type T taken from a reader; returned to the reader on destruction / reset().
template <class T>
class Loan {
 public:
  Loan() = default;
  Loan(const Loan&) = delete;
  Loan& operator=(const Loan&) = delete;
  ~Loan() { reset(); }
  // Takes the next sample; true with valid data in get(), false when the reader has none left.
  // Samples without data (disposals, unregistrations) are dropped.
  bool take(dds_entity_t reader) {
    reset();
    for (;;) {
      void* buf[1] = {nullptr};
      dds_sample_info_t info;
      dds_return_t n = dds_take(reader, buf, &info, 1, 1);
      check_rc(n, "take");
      if (n == 0) return false;
      reader_ = reader;
      buf_ = buf[0];
      if (info.valid_data) return true;
      reset();
    }
  }
  void reset() {
    if (buf_ != nullptr) {
      void* buf[1] = {buf_};
      dds_return_loan(reader_, buf, 1);
      buf_ = nullptr;
    }
  }
  const T* get() const { return static_cast<const T*>(buf_); }
  const T* operator->() const { return get(); }
  explicit operator bool() const { return buf_ != nullptr; }

 private:
  dds_entity_t reader_ = 0;
  void* buf_ = nullptr;
};

dds_sequence_double seq(std::vector<double>& v) {
  return {static_cast<uint32_t>(v.size()), static_cast<uint32_t>(v.size()), v.data(), false};
}

uint64_t random_token() {
  std::random_device rd;
  uint64_t t = (uint64_t{rd()} << 32) ^ rd() ^ (uint64_t(::getpid()) << 16) ^
               uint64_t(Clock::now().time_since_epoch().count());
  return t == 0 ? 1 : t;
}

// ------------------------------------------------------------------------------------------------------
// Participant side

class DdsParticipantLink final : public ParticipantLink {
 public:
  DdsParticipantLink(const Uri& uri, const Deadlines& d) : dom_(uri, d), uri_(uri) {
    ws_ = dom_.waitset();
    declaration_wr_ = dom_.writer(dom_.topic(&drench_wire_Declaration_desc, "declaration"), true, 1);
    verdict_rd_ = dom_.reader(dom_.topic(&drench_wire_Verdict_desc, "verdict"), true, 16, ws_);
    verdict_watch_ = PeerWatch(verdict_rd_);
  }

  ~DdsParticipantLink() override {
    corrections_.reset();
    // Deleting the DDS participant unmatches every writer at once: the daemon sees this one leave.
  }

  Welcome join(const Declaration& d) override {
    if (joined_) throw TransportError(Kind::bad_input, "", d.name + ": join() called twice");
    name_ = d.name;
    declared_repeats_ = d.repeats;
    const auto deadline = Clock::now() + dom_.deadlines().join;
    token_ = random_token();
    drench_wire_Declaration w{};
    w.token = token_;
    w.name = const_cast<char*>(d.name.c_str());
    w.role = static_cast<uint32_t>(d.role);
    w.protocol_version = d.protocol_version;
    w.library_version = d.library_version;
    w.points = d.points;
    w.repeats = d.repeats;
    w.pid = static_cast<int32_t>(::getpid());
    w.triangles = {static_cast<uint32_t>(3 * d.triangles.size()),
                   static_cast<uint32_t>(3 * d.triangles.size()),
                   const_cast<int32_t*>(d.triangles.empty() ? nullptr : d.triangles.front().data()), false};
    check_rc(dds_write(declaration_wr_, &w), "write declaration");
    auto resend = Clock::now() + kRedeclare;

    Welcome welcome;
    bool answered = false;
    do {
      // Said again now and then: a daemon answers a token once and repeats that answer.
      if (Clock::now() >= resend) {
        check_rc(dds_write(declaration_wr_, &w), "write declaration");
        resend = Clock::now() + kRedeclare;
      }
      const bool gone = verdict_watch_.died();  // before the data: what it wrote before going is here
      Loan<drench_wire_Verdict> v;
      while (!answered && v.take(verdict_rd_)) {
        if (v->token != token_) continue;
        if (!v->accepted) throw TransportError(Kind::refused, kCoupler, v->message);
        welcome = {v->windows, v->t0, v->dt};
        answered = true;
      }
      if (answered) break;
      if (gone)
        throw TransportError(Kind::peer_died, kCoupler, "drench-coupler died before answering " + name_);
    } while (wait_slice(ws_, deadline, dom_.deadlines()));
    if (!answered)
      throw TransportError(Kind::timeout, kCoupler,
                           "drench-coupler did not answer " + name_ + "'s declaration within " +
                               ms(dom_.deadlines().join) + " (is it running on dds://" +
                               std::to_string(uri_.domain) + "/" + uri_.session + "?)");

    // Accepted: open this participant's own topics and wait until the daemon is matched on all three.
    const std::string esc = escape(name_);
    window_rd_ = dom_.reader(dom_.topic(&drench_wire_Window_desc, "window_" + esc), false, 0, ws_);
    state_wr_ = dom_.writer(dom_.topic(&drench_wire_State_desc, "state_" + esc), false, 0);
    corrections_rd_ =
        dom_.reader(dom_.topic(&drench_wire_Corrections_desc, "corrections_" + esc), false, 0, ws_);
    window_watch_ = PeerWatch(window_rd_);
    corrections_watch_ = PeerWatch(corrections_rd_);
    while (publication_matches(state_wr_) == 0 || !corrections_watch_.seen() || !window_watch_.seen()) {
      const bool gone = verdict_watch_.died();
      if (gone)
        throw TransportError(Kind::peer_died, kCoupler, "drench-coupler died while " + name_ + " joined");
      if (!wait_slice(ws_, deadline, dom_.deadlines()))
        throw TransportError(
            Kind::timeout, kCoupler,
            "drench-coupler accepted " + name_ + " but did not connect within " + ms(dom_.deadlines().join));
    }
    joined_ = true;
    return welcome;
  }

  std::optional<WindowInfo> next_window() override {
    require_joined("next_window");
    corrections_.reset();
    const auto deadline = Clock::now() + dom_.deadlines().window;
    for (;;) {
      const bool gone = window_watch_.died();  // before the data: what it wrote before going is here
      take_windows();
      if (pending_) {
        auto w = *pending_;
        if (w.state == drench_wire_finished) {
          done_ = true;
          return std::nullopt;
        }
        if (w.state == drench_wire_aborted) {
          done_ = true;
          throw TransportError(Kind::aborted, kCoupler, w.message);
        }
        if (!have_window_ || w.info.index != window_.index) {
          pending_.reset();
          window_ = w.info;
          have_window_ = true;
          published_ = false;
          iteration_ = repeat_ = 0;
          return window_;
        }
        pending_.reset();  // a repeat of the current window
      }
      if (done_) return std::nullopt;
      if (gone) throw TransportError(Kind::peer_died, kCoupler, "drench-coupler died (its DDS liveliness lapsed)");
      if (!wait_slice(ws_, deadline, dom_.deadlines()))
        throw TransportError(Kind::timeout, kCoupler,
                             "drench-coupler announced no window within " + ms(dom_.deadlines().window) +
                                 " (" + name_ + " waiting after window " +
                                 (have_window_ ? std::to_string(window_.index) : std::string("none")) + ")");
    }
  }

  StateBuffers state(uint64_t n) override {
    require_joined("state");
    if (const std::string why = state_size_refusal(n); !why.empty())  // 2^31 points blocked in resize()
      throw TransportError(Kind::bad_input, "", "participant '" + name_ + "': " + why);
    x0_.resize(3 * n);
    x1_.resize(3 * n);
    w_.resize(n);
    reactions_.clear();
    return {x0_, x1_, w_};
  }

  std::span<double> reactions(uint64_t m) override {
    require_joined("reactions");
    if (m > kMaxBoundarySamples)
      throw TransportError(Kind::bad_input, "", "participant '" + name_ + "': reactions(" + std::to_string(m) +
                                                    "): more than " + std::to_string(kMaxBoundarySamples));
    reactions_.resize(3 * m);
    return reactions_;
  }

  void publish() override {
    require_joined("publish");
    if (!have_window_) throw TransportError(Kind::bad_input, "", name_ + ": publish() before next_window()");
    if (repeat_) {  // the daemon asked for this repeat of the window
      iteration_ = repeat_;
      repeat_ = 0;
      corrections_.reset();
    }
    drench_wire_State s{};
    s.window = window_.index;
    s.iteration = iteration_;
    s.leaving = false;
    s.error = const_cast<char*>("");
    s.x0 = seq(x0_);
    s.x1 = seq(x1_);
    s.inv_mass = seq(w_);
    s.reactions = seq(reactions_);
    check_rc(dds_write(state_wr_, &s), name_ + ": write state");
    published_ = true;
  }

  std::span<const WireCorrection> corrections() override {
    require_joined("corrections");
    if (!published_) throw TransportError(Kind::bad_input, "", name_ + ": corrections() before publish()");
    const auto deadline = Clock::now() + dom_.deadlines().window;
    for (;;) {
      // Sampled before the data: once the writer is gone, everything it wrote has arrived (it lingers
      // until acknowledged), so "gone before, and nothing here after" is a death, not a race.
      const bool gone = corrections_watch_.died();
      if (!corrections_) {
        while (corrections_.take(corrections_rd_)) {
          if (corrections_->window == window_.index && corrections_->iteration == iteration_) break;
          corrections_.reset();  // a stale window's
        }
      }
      if (corrections_) {
        const auto& p = corrections_->points;
        repeat_ = declared_repeats_ ? corrections_->repeat : 0;
        return {reinterpret_cast<const WireCorrection*>(p._buffer), p._length};
      }
      // Topics are not ordered among each other: the next window (or the end) may overtake these
      // corrections, which the daemon wrote first. Only an abort ends the wait.
      take_windows();
      if (pending_ && pending_->state == drench_wire_aborted) {
        done_ = true;
        throw TransportError(Kind::aborted, kCoupler, pending_->message);
      }
      if (gone) throw TransportError(Kind::peer_died, kCoupler, "drench-coupler died (its DDS liveliness lapsed)");
      if (!wait_slice(ws_, deadline, dom_.deadlines()))
        throw TransportError(Kind::timeout, kCoupler,
                             "drench-coupler sent " + name_ + " no corrections for window " +
                                 std::to_string(window_.index) + " within " + ms(dom_.deadlines().window));
    }
  }

  uint32_t repeat() const override { return repeat_; }

  std::span<const double> boundary() const override {
    if (!corrections_) return {};
    return {corrections_->boundary._buffer, corrections_->boundary._length};
  }

  void leave(const std::string& error) override {
    if (!joined_ || left_) return;
    left_ = true;
    if (error.empty() || done_) return;
    drench_wire_State s{};
    s.window = window_.index;
    s.leaving = true;
    s.error = const_cast<char*>(error.c_str());
    if (dds_write(state_wr_, &s) >= 0) dds_wait_for_acks(state_wr_, DDS_MSECS(1000));
  }

 private:
  struct PendingWindow {
    WindowInfo info;
    drench_wire_WindowState state;
    std::string message;
  };

  void require_joined(const char* call) const {
    if (!joined_) throw TransportError(Kind::bad_input, "", std::string(call) + "() before join()");
  }

  // Moves the newest window sample (if any) into pending_; an end of session wins over a window.
  void take_windows() {
    Loan<drench_wire_Window> w;
    while (w.take(window_rd_)) {
      if (pending_ && pending_->state != drench_wire_running) continue;
      pending_ = PendingWindow{{w->index, w->t, w->dt}, w->state, w->message ? w->message : ""};
    }
  }

  Domain dom_;
  Uri uri_;
  std::string name_;
  uint64_t token_ = 0;
  uint32_t iteration_ = 0, repeat_ = 0;  // this pass of the window; the repeat its corrections asked for
  bool declared_repeats_ = false;
  dds_entity_t ws_ = 0, declaration_wr_ = 0, verdict_rd_ = 0, window_rd_ = 0;
  dds_entity_t state_wr_ = 0, corrections_rd_ = 0;
  PeerWatch verdict_watch_, window_watch_, corrections_watch_;
  std::optional<PendingWindow> pending_;
  WindowInfo window_;
  bool have_window_ = false, published_ = false, joined_ = false, left_ = false, done_ = false;
  std::vector<double> x0_, x1_, w_, reactions_;
  Loan<drench_wire_Corrections> corrections_;
};

// ------------------------------------------------------------------------------------------------------
// Daemon side

class DdsCouplerLink final : public CouplerLink {
 public:
  DdsCouplerLink(const Uri& uri, const Deadlines& d) : dom_(uri, d), uri_(uri) {
    accept_ws_ = dom_.waitset();
    declaration_rd_ =
        dom_.reader(dom_.topic(&drench_wire_Declaration_desc, "declaration"), true, 16, accept_ws_);
    verdict_wr_ = dom_.writer(dom_.topic(&drench_wire_Verdict_desc, "verdict"), true, 1);
  }

  ~DdsCouplerLink() override {
    try {
      if (!finished_) finish("drench-coupler closed the session before it finished");
    } catch (...) {
    }
    for (auto& m : members_) m.state->reset();
  }

  std::vector<Member> accept(const std::vector<std::string>& expected, const Welcome& w) override {
    welcome_ = w;
    const auto deadline = Clock::now() + dom_.deadlines().join;
    for (;;) {
      refuse_or_accept_declarations(expected);
      if (members_.size() == expected.size()) break;
      if (!wait_slice(accept_ws_, deadline, dom_.deadlines())) {
        std::string missing, joined;
        for (const auto& e : expected) {
          bool in = std::any_of(members_.begin(), members_.end(),
                                [&](const MemberPipe& m) { return m.member.declaration.name == e; });
          std::string& list = in ? joined : missing;
          list += (list.empty() ? "" : ", ") + e;
        }
        throw TransportError(Kind::timeout, missing.substr(0, missing.find(',')),
                             "participants did not join dds://" + std::to_string(uri_.domain) + "/" +
                                 uri_.session + " within " + ms(dom_.deadlines().join) + ": " + missing +
                                 (joined.empty() ? "" : " (joined: " + joined + ")"));
      }
    }
    // Every member must be matched both ways before a window starts.
    for (auto& m : members_) {
      while (!m.watch.seen() || publication_matches(m.corrections_wr) == 0 ||
             publication_matches(m.window_wr) == 0) {
        refuse_or_accept_declarations(expected);
        for (auto& other : members_)
          if (other.watch.died())
            throw TransportError(Kind::peer_died, other.member.declaration.name,
                                 "participant '" + other.member.declaration.name + "' died while the session was starting");
        if (!wait_slice(m.ws, deadline, dom_.deadlines()))
          throw TransportError(Kind::timeout, m.member.declaration.name,
                               m.member.declaration.name + " was accepted but did not connect within " +
                                   ms(dom_.deadlines().join));
      }
    }
    std::vector<Member> out;
    for (const auto& e : expected)
      for (auto& m : members_)
        if (m.member.declaration.name == e) out.push_back(m.member);
    // Members in `expected`'s order, as gather(i) and scatter(i) index them.
    std::vector<MemberPipe> ordered;
    for (const auto& e : expected)
      for (auto& m : members_)
        if (m.member.declaration.name == e) ordered.push_back(std::move(m));
    members_ = std::move(ordered);
    accepted_ = true;
    return out;
  }

  void begin_window(const WindowInfo& w) override {
    if (!accepted_) throw TransportError(Kind::bad_input, "", "begin_window() before accept()");
    refuse_all_declarations("the session " + uri_.session + " is already running");
    window_ = w;
    drench_wire_Window s{};
    s.index = w.index;
    s.t = w.t;
    s.dt = w.dt;
    s.state = drench_wire_running;
    s.message = const_cast<char*>("");
    for (auto& m : members_) {
      m.iteration = 0;
      check_rc(dds_write(m.window_wr, &s), "write window to " + m.member.declaration.name);
    }
  }

  StateView gather(size_t i) override {
    auto& m = member(i);
    const std::string& name = m.member.declaration.name;
    m.state->reset();
    const auto deadline = Clock::now() + dom_.deadlines().window;
    for (;;) {
      const bool gone = m.watch.died();  // before the data: what it wrote before going is here
      while (m.state->take(m.state_rd)) {
        const auto* s = m.state->get();
        if (s->leaving) {
          std::string error = s->error ? s->error : "";
          m.state->reset();
          if (error.empty()) throw TransportError(Kind::peer_died, name, name + " left the session");
          throw TransportError(Kind::aborted, name, "participant '" + name + "' left the session: " + error);
        }
        if (s->window == window_.index && s->iteration == m.iteration)
          return {s->window,
                  {s->x0._buffer, s->x0._length},
                  {s->x1._buffer, s->x1._length},
                  {s->inv_mass._buffer, s->inv_mass._length},
                  {s->reactions._buffer, s->reactions._length}};
        m.state->reset();  // a stale window's
      }
      if (gone) throw TransportError(Kind::peer_died, name, "participant '" + name + "' died (its DDS liveliness lapsed)");
      if (!wait_slice(m.ws, deadline, dom_.deadlines()))
        throw TransportError(Kind::timeout, name,
                             "participant '" + name + "' did not answer within " + ms(dom_.deadlines().window) + " (state of window " + std::to_string(window_.index) + ")");
    }
  }

  void scatter(size_t i, std::span<const WireCorrection> c, uint32_t repeat,
               std::span<const double> boundary) override {
    auto& m = member(i);
    if (boundary.size() > kBoundaryValues * kMaxBoundarySamples || boundary.size() % kBoundaryValues != 0)
      throw TransportError(Kind::bad_input, "", "drench-coupler: " + std::to_string(boundary.size()) +
                                                    " boundary values for " + m.member.declaration.name);
    m.state->reset();
    drench_wire_Corrections s{};
    s.window = window_.index;
    s.iteration = m.iteration;
    s.repeat = repeat;
    m.iteration = repeat;
    s.points = {static_cast<uint32_t>(c.size()), static_cast<uint32_t>(c.size()),
                reinterpret_cast<drench_wire_Correction*>(const_cast<WireCorrection*>(c.data())), false};
    s.boundary = {static_cast<uint32_t>(boundary.size()), static_cast<uint32_t>(boundary.size()),
                  const_cast<double*>(boundary.data()), false};
    check_rc(dds_write(m.corrections_wr, &s), "write corrections for " + m.member.declaration.name);
  }

  void finish(const std::string& error) override {
    if (finished_) return;
    finished_ = true;
    refuse_all_declarations(error.empty() ? "the session " + uri_.session + " has finished" : error);
    drench_wire_Window s{};
    s.index = window_.index;
    s.t = window_.t;
    s.dt = window_.dt;
    s.state = error.empty() ? drench_wire_finished : drench_wire_aborted;
    s.message = const_cast<char*>(error.c_str());
    for (auto& m : members_) dds_write(m.window_wr, &s);  // best effort: some may be gone already
    // So that the daemon may exit at once: the last corrections and the end reach every connected
    // participant first.
    // Interrupted: a participant killed with us still looks matched until its lease ends; do not wait for it.
    const auto until = Clock::now() + (cancelled(dom_.deadlines()) ? kInterruptedAck : kFinishAck);
    auto left = [&] {
      return std::max<int64_t>(
          0, std::chrono::duration_cast<std::chrono::nanoseconds>(until - Clock::now()).count());
    };
    for (auto& m : members_) {
      dds_wait_for_acks(m.corrections_wr, left());
      dds_wait_for_acks(m.window_wr, left());
    }
  }

 private:
  struct MemberPipe {
    Member member;
    dds_entity_t ws = 0, state_rd = 0, corrections_wr = 0, window_wr = 0;
    PeerWatch watch;
    uint32_t iteration = 0;  // the pass of the current window whose state gather() takes next
    std::unique_ptr<Loan<drench_wire_State>> state = std::make_unique<Loan<drench_wire_State>>();
  };

  MemberPipe& member(size_t i) {
    if (i >= members_.size())
      throw TransportError(Kind::bad_input, "", "no member " + std::to_string(i) + " in this session");
    return members_[i];
  }

  void answer(uint64_t token, bool accepted, const std::string& message) {
    answered_[token] = {accepted, message};
    drench_wire_Verdict v{};
    v.token = token;
    v.accepted = accepted;
    v.message = const_cast<char*>(message.c_str());
    v.windows = welcome_.windows;
    v.t0 = welcome_.t0;
    v.dt = welcome_.dt;
    check_rc(dds_write(verdict_wr_, &v), "write verdict");
  }

  // A declaration said again (its participant missed the answer, or was early): the same answer again.
  bool repeat_answer(uint64_t token) {
    auto it = answered_.find(token);
    if (it == answered_.end()) return false;
    const auto verdict = it->second;
    answer(token, verdict.first, verdict.second);
    return true;
  }

  void refuse_all_declarations(const std::string& why) {
    Loan<drench_wire_Declaration> d;
    while (d.take(declaration_rd_))
      if (!repeat_answer(d->token))
        answer(d->token, false, "participant '" + std::string(d->name ? d->name : "") + "': refused: " + why);
  }

  static Declaration to_declaration(const drench_wire_Declaration& w) {
    Declaration d;
    d.name = w.name ? w.name : "";
    d.role = static_cast<Role>(w.role);
    d.protocol_version = w.protocol_version;
    d.library_version = w.library_version;
    d.points = w.points;
    d.repeats = w.repeats;
    d.triangles.resize(w.triangles._length / 3);
    if (!d.triangles.empty())
      std::memcpy(d.triangles.data(), w.triangles._buffer, d.triangles.size() * sizeof(d.triangles[0]));
    return d;
  }

  void refuse_or_accept_declarations(const std::vector<std::string>& expected) {
    Loan<drench_wire_Declaration> w;
    while (w.take(declaration_rd_)) {
      if (repeat_answer(w->token)) continue;
      Declaration d = to_declaration(*w.get());
      std::string why;
      if (w->triangles._length % 3 != 0)
        why = "participant '" + d.name + "': field 'triangles' has " + std::to_string(w->triangles._length) +
              " indices, not a multiple of 3";
      else if (w->role < 1 || w->role > 3)
        why =
            "participant '" + d.name + "': field 'role' is " + std::to_string(w->role) + ", not a known role";
      else
        why = check_declaration(d);
      if (why.empty() && std::find(expected.begin(), expected.end(), d.name) == expected.end()) {
        std::string names;
        for (const auto& e : expected) names += (names.empty() ? "" : ", ") + e;
        why = "participant '" + d.name + "': field 'name': the scene has no participant of that name (it names " + names + ")";
      }
      if (why.empty() && std::any_of(members_.begin(), members_.end(), [&](const MemberPipe& m) {
            return m.member.declaration.name == d.name;
          }))
        why = "participant '" + d.name + "': field 'name': a participant of that name already joined";
      if (!why.empty()) {
        answer(w->token, false, why);
        continue;
      }
      MemberPipe m;
      m.member.declaration = std::move(d);
      m.member.pid = w->pid;
      const std::string esc = escape(m.member.declaration.name);
      m.ws = dom_.waitset();
      m.state_rd = dom_.reader(dom_.topic(&drench_wire_State_desc, "state_" + esc), false, 0, m.ws);
      m.corrections_wr =
          dom_.writer(dom_.topic(&drench_wire_Corrections_desc, "corrections_" + esc), false, 0);
      m.window_wr = dom_.writer(dom_.topic(&drench_wire_Window_desc, "window_" + esc), false, 0);
      m.watch = PeerWatch(m.state_rd);
      members_.push_back(std::move(m));
      answer(w->token, true, "");
    }
  }

  Domain dom_;
  Uri uri_;
  Welcome welcome_;
  WindowInfo window_;
  dds_entity_t accept_ws_ = 0, declaration_rd_ = 0, verdict_wr_ = 0;
  std::map<uint64_t, std::pair<bool, std::string>> answered_;  // token -> verdict already sent
  std::vector<MemberPipe> members_;
  bool accepted_ = false, finished_ = false;
};

}  // namespace

std::unique_ptr<ParticipantLink> make_dds_participant_link(const Uri& uri, const Deadlines& d) {
  return std::make_unique<DdsParticipantLink>(uri, d);
}

std::unique_ptr<CouplerLink> make_dds_coupler_link(const Uri& uri, const Deadlines& d) {
  return std::make_unique<DdsCouplerLink>(uri, d);
}

}  // namespace drench::transport
