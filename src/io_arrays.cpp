#include <fcntl.h>
#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <random>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
namespace fs = std::filesystem;

namespace detail {

namespace {
std::string temporary_prefix(const fs::path& file) {
  return fmt::format(".{}.tmp-", file.filename().string());
}
}  // namespace

fs::path temporary_beside(const fs::path& file) {
  static thread_local std::random_device rd;
  const fs::path parent = file.has_parent_path() ? file.parent_path() : fs::path(".");
  return parent / fmt::format("{}{}-{:08x}", temporary_prefix(file), ::getpid(), rd());
}

void remove_stale_temporaries(const fs::path& file) {
  const fs::path parent = file.has_parent_path() ? file.parent_path() : fs::path(".");
  const std::string prefix = temporary_prefix(file);
  std::error_code ec;
  for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    // PID-RANDOM after the prefix; anything else is not ours to remove.
    const char* first = name.data() + prefix.size();
    const char* last = name.data() + name.size();
    long pid = 0;
    const auto [dash, err] = std::from_chars(first, last, pid);
    if (err != std::errc() || dash == first || dash == last || *dash != '-' || pid <= 0) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // still running
    std::error_code remove_ec;
    fs::remove_all(it->path(), remove_ec);
  }
}

}  // namespace detail

void write_file_atomically(const fs::path& file, const std::string& content, Replace replace) {
  const fs::path parent = file.has_parent_path() ? file.parent_path() : fs::path(".");
  if (!fs::is_directory(parent))
    throw DataError(file.string(), 0,
                    fmt::format("cannot write: directory {} does not exist", parent.string()));
  if (fs::is_directory(file)) throw DataError(file.string(), 0, "cannot write: is a directory");
  // What a killed writer left (a named temporary file, on filesystems without O_TMPFILE).
  detail::remove_stale_temporaries(file);
  auto temporary_name = [&] { return detail::temporary_beside(file); };
  auto exists = [&] {
    return DataError(file.string(), 0, "exists; not replacing it (use --force)");
  };
  // Moves a complete temporary file over `file`; on failure removes it.
  auto rename_into_place = [&](const fs::path& tmp) {
    std::error_code ec;
    fs::rename(tmp, file, ec);
    if (ec) {
      fs::remove(tmp, ec);
      throw DataError(file.string(), 0, fmt::format("cannot replace: {}", ec.message()));
    }
  };
  // First choice: an unnamed file (O_TMPFILE) given its name only once complete, so that a
  // process killed while writing leaves nothing behind (a named temporary file once stayed for
  // ever). Filesystems without O_TMPFILE, or no /proc, take the named temporary file below.
  if (const int fd = ::open(parent.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0666); fd >= 0) {
    std::size_t done = 0;
    while (done < content.size()) {
      const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        ::close(fd);
        throw DataError(file.string(), 0, "write failed (disk full?); nothing was changed");
      }
      done += static_cast<std::size_t>(n);
    }
    const std::string self = fmt::format("/proc/self/fd/{}", fd);
    const fs::path target = replace == Replace::no ? file : temporary_name();
    const int linked =
        ::linkat(AT_FDCWD, self.c_str(), AT_FDCWD, target.c_str(), AT_SYMLINK_FOLLOW);
    const int error = errno;
    ::close(fd);
    if (linked == 0) {
      if (replace == Replace::yes) rename_into_place(target);  // a name for this call alone
      return;
    }
    if (error == EEXIST && replace == Replace::no) throw exists();
    // Any other failure to link (no /proc): the named temporary file below.
  }
  const fs::path tmp = temporary_name();
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw DataError(file.string(), 0, "cannot write: temporary file cannot be created");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      out.close();
      std::error_code ec;
      fs::remove(tmp, ec);
      throw DataError(file.string(), 0, "write failed (disk full?); nothing was changed");
    }
  }
  if (replace == Replace::yes) return rename_into_place(tmp);
  // link(2) is the existence check and the creation in one step.
  const int linked = ::link(tmp.c_str(), file.c_str());
  const int error = errno;
  std::error_code ec;
  fs::remove(tmp, ec);
  if (linked == 0) return;
  if (error == EEXIST) throw exists();
  throw DataError(file.string(), 0, fmt::format("cannot create: {}", std::strerror(error)));
}

void write_npy(const fs::path& file, const double* data, std::size_t rows, std::size_t cols) {
  std::string header =
      fmt::format("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}", rows, cols);
  // Magic (6) + version (2) + header length (2) + header + '\n', padded to a multiple of 64.
  const std::size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  const auto len = static_cast<std::uint16_t>(header.size());
  out += static_cast<char>(len & 0xff);
  out += static_cast<char>(len >> 8);
  out += header;
  const std::size_t bytes = rows * cols * sizeof(double);
  const std::size_t at = out.size();
  out.resize(at + bytes);
  if (bytes) std::memcpy(out.data() + at, data, bytes);  // x86-64 and aarch64 are little-endian
  write_file_atomically(file, out);
}

NpyArray read_npy(const fs::path& file) {
  const std::string name = file.string();
  const std::string bytes = detail::read_text_file(file);
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0)
    throw DataError(name, 0, "not a .npy file (bad magic)");
  if (bytes[6] != 1) throw DataError(name, 0, "only .npy format version 1 is supported");
  const std::size_t len = static_cast<unsigned char>(bytes[8]) |
                          (static_cast<std::size_t>(static_cast<unsigned char>(bytes[9])) << 8);
  if (bytes.size() < 10 + len) throw DataError(name, 0, "truncated .npy header");
  const std::string header = bytes.substr(10, len);
  if (header.find("'<f8'") == std::string::npos)
    throw DataError(name, 0, "only little-endian float64 arrays are supported");
  if (header.find("'fortran_order': False") == std::string::npos)
    throw DataError(name, 0, "only C-order arrays are supported");
  NpyArray a;
  auto lp = header.find('('), rp = header.find(')');
  if (lp == std::string::npos || rp == std::string::npos)
    throw DataError(name, 0, "no shape in header");
  if (std::sscanf(header.c_str() + lp, "(%zu, %zu)", &a.rows, &a.cols) != 2)
    throw DataError(name, 0, "only 2-D arrays are supported");
  const std::size_t n = a.rows * a.cols;
  if (bytes.size() != 10 + len + n * sizeof(double))
    throw DataError(name, 0, fmt::format("size does not match shape ({}, {})", a.rows, a.cols));
  a.data.resize(n);
  if (n) std::memcpy(a.data.data(), bytes.data() + 10 + len, n * sizeof(double));
  return a;
}

}  // namespace hgg
