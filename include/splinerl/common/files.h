// Whole-file text I/O shared by the training loop and the experiments.
#pragma once

#include <filesystem>
#include <string>

namespace splinerl {

// The whole file as a string; raises std::runtime_error "cannot read PATH".
std::string read_text_file(const std::filesystem::path& path);

// Writes `content` to PATH.tmp and renames it over `path`, so a reader (or a run cut off
// mid-write) never sees half a file; raises std::runtime_error naming the file.
void write_file_atomic(const std::filesystem::path& path, const std::string& content);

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

}  // namespace splinerl
