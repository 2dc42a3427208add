// Whole-file text I/O shared by the training loop and the experiments.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace splinerl {

// The whole file as a string; raises std::runtime_error "cannot read PATH".
std::string read_text_file(const std::filesystem::path& path);

// Writes `content` to PATH.tmp, syncs it, renames it over `path` and syncs the directory,
// so a reader (or a run cut off mid-write, or a machine that loses power) never sees half a
// file, and the previous version stays until the new one is complete; raises
// std::runtime_error naming the file.
void write_file_atomic(const std::filesystem::path& path, const std::string& content);

// Replaces PATH, as write_file_atomic does, by its first `bytes` bytes followed by
// `append`, copying through a small buffer (a log of any length is cut in constant
// memory); raises std::runtime_error naming the file.
void write_prefix_atomic(const std::filesystem::path& path, uint64_t bytes, const std::string& append = "");

// Makes a file's contents and its directory entry durable (fsync of both); raises
// std::runtime_error naming the file.
void sync_file_and_directory(const std::filesystem::path& path);

// Checkpoint files: the bytes of a LibTorch archive followed by a 24-byte trailer, the
// magic "SPLCKPT2", the archive's length and a 64-bit hash of it (both little endian), so
// that a truncated, zeroed or bit-flipped file is refused on load instead of being
// trained on. kCheckpointTrailer is the trailer's size.
constexpr size_t kCheckpointTrailer = 24;
// A hash of `size` bytes, continued from `h` (start from kHashSeed): 64-bit FNV-1a over
// 8-byte words, then the tail byte by byte.
constexpr uint64_t kHashSeed = 1469598103934665603ull;
uint64_t hash_bytes(const void* data, size_t size, uint64_t h = kHashSeed);
// The trailer for an archive of `size` bytes with hash `h`.
std::string checkpoint_trailer(uint64_t size, uint64_t h);
// Checks the trailer of a checkpoint file's bytes: returns the archive's length (the bytes
// before the trailer), or raises std::runtime_error naming `file` and what is wrong (no
// trailer: "has no checksum"; a length or hash that does not match: damaged).
size_t verify_checkpoint_bytes(const std::string& bytes, const std::filesystem::path& file);

// An exclusive advisory lock (flock) on PATH, created if missing, held for the object's
// lifetime and released by the kernel if the process dies. Raises std::runtime_error with
// `busy_message` when another process holds it, or naming the file when it cannot be
// opened. Two trainers writing one run directory would interleave its files.
class FileLock {
 public:
  FileLock(const std::filesystem::path& path, const std::string& busy_message);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_ = -1;
};

// A log file that grows by whole lines (episodes.csv, eval.csv). append() writes a row
// completely or not at all: when the write fails (disk full, I/O error) the file is cut
// back to its length before the row and std::runtime_error names the file and the
// reason, so no half-written row is left and the failure is not silent.
class AppendFile {
 public:
  AppendFile() = default;
  // Opens (creating if missing) PATH for appending; raises std::runtime_error naming it.
  explicit AppendFile(const std::filesystem::path& path);
  ~AppendFile();
  AppendFile(AppendFile&& other) noexcept;
  AppendFile& operator=(AppendFile&& other) noexcept;
  AppendFile(const AppendFile&) = delete;
  AppendFile& operator=(const AppendFile&) = delete;
  void append(const std::string& text);
  bool is_open() const { return fd_ >= 0; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

}  // namespace splinerl
