#include "splinerl/common/files.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace splinerl {

std::string read_text_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

namespace {

void sync_path(const std::filesystem::path& p, bool directory) {
  const int fd = ::open(p.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error("cannot open " + p.string() + " to sync it: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  // Some file systems cannot sync a directory (EINVAL); the rename is then as durable as
  // they make it.
  if (rc != 0 && !(directory && (err == EINVAL || err == EROFS))) {
    throw std::runtime_error("cannot sync " + p.string() + ": " + std::strerror(err));
  }
}

}  // namespace

void sync_file_and_directory(const std::filesystem::path& path) {
  sync_path(path, false);
  const auto parent = path.parent_path();
  sync_path(parent.empty() ? std::filesystem::path(".") : parent, true);
}

namespace {

// PATH.tmp, written and then renamed over PATH by commit(): synced first, the directory
// after. Destroyed uncommitted (an error on the way), it is removed: nothing half-written
// is left behind, and PATH stays as it was.
class TempFile {
 public:
  explicit TempFile(const std::filesystem::path& path) : path_(path), tmp_(path) {
    tmp_ += ".tmp";
    fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) throw std::runtime_error("cannot write " + tmp_.string() + ": " + std::strerror(errno));
  }
  ~TempFile() {
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) {
      std::error_code ec;
      std::filesystem::remove(tmp_, ec);
    }
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;

  void write(const char* p, size_t n) {
    while (n > 0) {
      const ssize_t w = ::write(fd_, p, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) throw std::runtime_error("failed writing " + tmp_.string() + ": " + std::strerror(errno));
      p += w;
      n -= static_cast<size_t>(w);
    }
  }
  void commit() {
    const int fd = std::exchange(fd_, -1);
    if (::fsync(fd) != 0) {
      const int err = errno;
      ::close(fd);
      throw std::runtime_error("failed writing " + tmp_.string() + ": " + std::strerror(err));
    }
    if (::close(fd) != 0) throw std::runtime_error("failed writing " + tmp_.string() + ": " + std::strerror(errno));
    std::filesystem::rename(tmp_, path_);
    committed_ = true;
    const auto parent = path_.parent_path();
    sync_path(parent.empty() ? std::filesystem::path(".") : parent, true);
  }

 private:
  std::filesystem::path path_, tmp_;
  int fd_ = -1;
  bool committed_ = false;
};

}  // namespace

void write_file_atomic(const std::filesystem::path& path, const std::string& content) {
  TempFile out(path);
  out.write(content.data(), content.size());
  out.commit();
}

void write_prefix_atomic(const std::filesystem::path& path, uint64_t bytes, const std::string& append) {
  const int in = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (in < 0) throw std::runtime_error("cannot read " + path.string() + ": " + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{in};
  TempFile out(path);
  std::string buffer(size_t(1) << 20, '\0');
  for (uint64_t left = bytes; left > 0;) {
    const ssize_t r = ::read(in, buffer.data(), static_cast<size_t>(std::min<uint64_t>(left, buffer.size())));
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) throw std::runtime_error("cannot read " + path.string() + ": " + std::strerror(errno));
    if (r == 0) {
      throw std::runtime_error("cannot read " + path.string() + ": it is shorter than " + std::to_string(bytes) +
                               " bytes");
    }
    out.write(buffer.data(), static_cast<size_t>(r));
    left -= static_cast<uint64_t>(r);
  }
  out.write(append.data(), append.size());
  out.commit();
}

uint64_t hash_bytes(const void* data, size_t size, uint64_t h) {
  constexpr uint64_t kPrime = 1099511628211ull;
  const auto* p = static_cast<const unsigned char*>(data);
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t w;
    std::memcpy(&w, p + i, 8);
    h = (h ^ w) * kPrime;
    h ^= h >> 29;
  }
  for (; i < size; ++i) h = (h ^ p[i]) * kPrime;
  return h;
}

namespace {
constexpr char kMagic[9] = "SPLCKPT2";
void put_u64(std::string& s, uint64_t v) {
  for (int i = 0; i < 8; ++i) s += static_cast<char>((v >> (8 * i)) & 0xff);
}
uint64_t get_u64(const std::string& s, size_t at) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + static_cast<size_t>(i)]);
  return v;
}
}  // namespace

std::string checkpoint_trailer(uint64_t size, uint64_t h) {
  std::string t(kMagic, 8);
  put_u64(t, size);
  put_u64(t, h);
  return t;
}

size_t verify_checkpoint_bytes(const std::string& bytes, const std::filesystem::path& file) {
  if (bytes.empty()) throw std::runtime_error("checkpoint " + file.string() + " is empty (0 bytes)");
  if (bytes.size() < kCheckpointTrailer ||
      bytes.compare(bytes.size() - kCheckpointTrailer, 8, kMagic, 8) != 0) {
    throw std::runtime_error("checkpoint " + file.string() + " has no checksum trailer (" +
                             std::to_string(bytes.size()) + " bytes): it is truncated or damaged, or not a "
                             "splinerl checkpoint, or was written before checkpoints carried one");
  }
  const size_t n = bytes.size() - kCheckpointTrailer;
  const uint64_t len = get_u64(bytes, n + 8), h = get_u64(bytes, n + 16);
  if (len != n) {
    throw std::runtime_error("checkpoint " + file.string() + " is damaged: its trailer says " + std::to_string(len) +
                             " bytes of archive, the file has " + std::to_string(n));
  }
  if (hash_bytes(bytes.data(), n) != h) {
    throw std::runtime_error("checkpoint " + file.string() + " is damaged: its contents do not match its checksum");
  }
  return n;
}

FileLock::FileLock(const std::filesystem::path& path, const std::string& busy_message) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot open lock file " + path.string() + ": " + std::strerror(errno));
  while (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    if (errno == EINTR) continue;
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) throw std::runtime_error(busy_message);
    throw std::runtime_error("cannot lock " + path.string() + ": " + std::strerror(err));
  }
}

FileLock::~FileLock() {
  if (fd_ >= 0) ::close(fd_);
}

AppendFile::AppendFile(const std::filesystem::path& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot append to " + path.string() + ": " + std::strerror(errno));
}

AppendFile::~AppendFile() {
  if (fd_ >= 0) ::close(fd_);
}

AppendFile::AppendFile(AppendFile&& other) noexcept : path_(std::move(other.path_)), fd_(other.fd_) { other.fd_ = -1; }

AppendFile& AppendFile::operator=(AppendFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(other.path_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

void AppendFile::append(const std::string& text) {
  if (fd_ < 0) throw std::runtime_error("AppendFile: append to a file that is not open");
  const off_t before = ::lseek(fd_, 0, SEEK_END);
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd_, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      // Cut back the part of the row that was written; the file ends with a whole row.
      if (before >= 0 && ::ftruncate(fd_, before) != 0) {
        throw std::runtime_error("cannot append to " + path_.string() + ": " + std::strerror(err) +
                                 "; and cutting off the half-written row failed: " + std::strerror(errno));
      }
      throw std::runtime_error("cannot append to " + path_.string() + ": " + std::strerror(err));
    }
    done += static_cast<size_t>(n);
  }
}

}  // namespace splinerl
