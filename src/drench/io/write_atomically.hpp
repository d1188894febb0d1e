#pragma once
// Internal to io/: a file appears complete or not at all.
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>

namespace drench::io_detail {

// Writes `file` through `fill(std::ostream&)` into a sibling temporary that is renamed over `file` once it is
// complete, so a reader (ParaView reloading, a crashed run's leftovers) never sees half a file.
template <class Fill>
void write_atomically(const std::filesystem::path& file, Fill&& fill) {
  std::filesystem::path tmp = file;
  tmp += ".tmp";
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) {
    const int err = errno;
    throw std::runtime_error(file.string() + ": cannot create file" +
                             (err != 0 ? std::string(" (") + std::strerror(err) + ")" : std::string()));
  }
  std::error_code ignored;
  try {
    fill(out);
    out.close();
  } catch (...) {
    std::filesystem::remove(tmp, ignored);
    throw;
  }
  if (!out) {
    std::filesystem::remove(tmp, ignored);
    throw std::runtime_error(file.string() + ": write failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, file, ec);
  if (ec) {
    std::filesystem::remove(tmp, ignored);
    throw std::runtime_error(file.string() + ": cannot replace file: " + ec.message());
  }
}

}  // namespace drench::io_detail
