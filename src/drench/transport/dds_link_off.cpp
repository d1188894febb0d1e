// The dds:// transport of a build without Cyclone DDS (DRENCH_WITH_DDS=OFF, library-only builds): every
// dds:// URI is refused, naming the option, so that a solver built for shared memory only says why.
#include "drench/transport/link.hpp"

namespace drench::transport {
namespace {

[[noreturn]] void refuse(const Uri& uri) {
  throw TransportError(TransportError::Kind::bad_input, "",
                       "dds://" + std::to_string(uri.domain) + "/" + uri.session +
                           ": this libdrench was built without DDS (DRENCH_WITH_DDS=OFF); use shm://" + uri.session);
}

}  // namespace

std::unique_ptr<ParticipantLink> make_dds_participant_link(const Uri& uri, const Deadlines&) { refuse(uri); }
std::unique_ptr<CouplerLink> make_dds_coupler_link(const Uri& uri, const Deadlines&) { refuse(uri); }

}  // namespace drench::transport
