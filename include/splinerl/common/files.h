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

}  // namespace splinerl
