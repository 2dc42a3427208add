// libFuzzer target: the checkpoint loader on arbitrary bytes (issue 20), both ways a
// checkpoint is read: `train --resume` (train::restore_checkpoint: checksum, format, the
// run's configuration, then the agent, the env state and the generator) and `eval` /
// `quantiles` (train::load_run: the policy and the episode).
//
// Input: one byte, then the file's bytes. The byte's low two bits pick the run the file is
// loaded into (0: DQN+SPL on CartPole, 1: DDPG+SPL on PointReach, 2: SAC+QR on PointReach;
// small networks and replay buffers, so that a real checkpoint is a few KiB); with bit 2
// clear the harness appends a valid checksum trailer to the bytes (common/files.h), so the
// fuzzer reaches LibTorch's archive reader and our loading code instead of stopping at the
// checksum (and only with the archive's layout unchanged, below); with bit 2 set the bytes
// are the whole file, trailer and all.
//
// Every refusal must be a std::exception whose message names the file and ends with what
// is wrong; anything else (a crash, a sanitizer report, a hang, a message that does not
// say which file or what) is a bug.
// SPLINERL_FUZZ_VERBOSE=1 prints every refusal (to see what an input reaches).
// With SPLINERL_FUZZ_SEEDS=DIR set, the target first writes a seed input per run into DIR
// (a real checkpoint of each, written by a short training run): how
// tests/fuzz/corpus/checkpoint was made.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/common/files.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"
#include "splinerl/train/trainer.h"

// A damaged length field in the archive's data.pkl makes LibTorch's unpickler ask for that
// many bytes at once (6.6 GB in one input, tests/fuzz/known-libtorch/). On most machines
// such a request fails or is only reserved; under AddressSanitizer it ends the process.
// So here, as on a machine with 1 GiB to give, a request beyond that throws
// std::bad_alloc, and the harness checks that it is refused like any unreadable file.
constexpr size_t kMaxAllocation = size_t(1) << 30;
void* operator new(size_t n) {
  void* p = n <= kMaxAllocation ? std::malloc(n == 0 ? 1 : n) : nullptr;
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void* operator new[](size_t n) { return operator new(n); }
void* operator new(size_t n, const std::nothrow_t&) noexcept { return n <= kMaxAllocation ? std::malloc(n == 0 ? 1 : n) : nullptr; }
void* operator new[](size_t n, const std::nothrow_t&) noexcept { return operator new(n, std::nothrow); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }

namespace fs = std::filesystem;
namespace sc = splinerl::config;
namespace st = splinerl::train;

namespace {

struct Target {
  std::string name;
  sc::RunConfig config;
  fs::path run_dir;  // config.toml and checkpoints/latest.pt, for load_run
  std::unique_ptr<splinerl::envs::Env> env;
  std::unique_ptr<splinerl::agents::Agent> agent;
  std::string reference;  // a real checkpoint of this run, without its trailer
  std::string code;       // its TorchScript code entries (the zip records of archive/code/)
  std::string directory;  // its zip central directory, to the end
  std::vector<bool> crc;  // the bytes of `directory` that are an entry's CRC-32 (they vary)
};

// The zip central directory's records: "PK\1\2", ..., the CRC-32 at bytes 16-19, the name's
// length at 28, the extra field's at 30, the comment's at 32, the name from 46.
std::vector<bool> crc_bytes(const std::string& dir) {
  std::vector<bool> mask(dir.size(), false);
  auto u16 = [&](size_t at) { return static_cast<size_t>(static_cast<uint8_t>(dir[at])) |
                                     static_cast<size_t>(static_cast<uint8_t>(dir[at + 1])) << 8; };
  for (size_t at = 0; at + 46 <= dir.size() && dir.compare(at, 4, std::string("PK\x01\x02", 4)) == 0;
       at += 46 + u16(at + 28) + u16(at + 30) + u16(at + 32)) {
    for (size_t i = 16; i < 20; ++i) mask[at + i] = true;
  }
  return mask;
}

bool same_layout(const std::string& bytes, const Target& t) {
  if (bytes.find(t.code) == std::string::npos || bytes.size() < t.directory.size()) return false;
  const size_t start = bytes.size() - t.directory.size();
  for (size_t i = 0; i < t.directory.size(); ++i) {
    if (!t.crc[i] && bytes[start + i] != t.directory[i]) return false;
  }
  return true;
}

const char* const kPresets[][2] = {
    {"dqn-spl-cartpole", "configs/cartpole/spl.toml"},
    {"ddpg-spl-pointreach", "configs/ddpg/spl.toml"},
    {"sac-qr-pointreach", "configs/sac/qr.toml"},
};

std::vector<std::string> small(const std::string& name) {
  std::vector<std::string> o = {"agent.replay_capacity=64", "agent.learning_starts=16", "run.eval_interval=0",
                                "agent.batch_size=4", "run.checkpoint_interval=1"};
  if (name.rfind("dqn", 0) == 0) {
    o.insert(o.end(), {"agent.hidden=[8]", "run.episodes=6"});
  } else {
    o.insert(o.end(), {"run.env=PointReach", "agent.actor_hidden=[8]", "agent.critic_hidden=[8]",
                       "agent.random_steps=16", "run.interval_unit=episodes", "run.steps=0", "run.episodes=4"});
  }
  return o;
}

fs::path source_root() {
  // The fuzz binary lives in BUILD/tests/fuzz; the presets are read from the source tree,
  // which SPLINERL_SOURCE_DIR names (CMake passes it at compile time).
  return fs::path(SPLINERL_SOURCE_DIR);
}

std::vector<Target>& targets() {
  static std::vector<Target> all = [] {
    const fs::path work = fs::temp_directory_path() / ("splinerl-fuzz-checkpoint-" + std::to_string(::getpid()));
    std::vector<Target> v;
    for (const auto& p : kPresets) {
      Target t;
      t.name = p[0];
      t.config = sc::parse_config(splinerl::read_text_file(source_root() / p[1]), small(t.name), p[1]);
      t.run_dir = work / t.name;
      fs::create_directories(t.run_dir / "checkpoints");
      std::ofstream(t.run_dir / "config.toml") << sc::to_toml(t.config);
      t.env = splinerl::envs::make_env(t.config.run.env, t.config.env);
      t.agent = splinerl::agents::make_agent(t.config, t.env->observation_size(), t.env->action_space());
      st::TrainOptions opt;
      opt.out_dir = (work / ("reference-" + t.name)).string();
      opt.quiet = true;
      st::train(t.config, opt);
      t.reference = splinerl::read_text_file(fs::path(opt.out_dir) / "checkpoints" / "latest.pt");
      t.reference.resize(t.reference.size() - splinerl::kCheckpointTrailer);
      const size_t first_code = t.reference.find("archive/code/");
      const size_t constants = t.reference.find("archive/constants.pkl");
      const size_t directory = t.reference.find(std::string("PK\x01\x02", 4));
      if (first_code == std::string::npos || constants == std::string::npos ||
          directory == std::string::npos || first_code < 30 || constants < 30) {
        std::fprintf(stderr, "fuzz_checkpoint: the reference checkpoint of %s is not laid out as expected\n",
                     t.name.c_str());
        std::abort();
      }
      // A local record's name starts 30 bytes after its "PK\3\4".
      t.code = t.reference.substr(first_code - 30, constants - first_code);
      t.directory = t.reference.substr(directory);
      t.crc = crc_bytes(t.directory);
      v.push_back(std::move(t));
    }
    return v;
  }();
  return all;
}

void write_bytes(const fs::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

void check_names_file(const std::exception& e, const fs::path& file) {
  static const bool verbose = std::getenv("SPLINERL_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "refused: %s\n", e.what());
  const std::string what = e.what();
  if (what.find(file.string()) == std::string::npos) {
    std::fprintf(stderr, "refusal does not name %s: %s\n", file.c_str(), e.what());
    std::abort();
  }
  const size_t after = what.rfind(file.string()) + file.string().size();
  if (what.size() < after + 8 || what.back() == ' ' || what.back() == '\n') {  // nothing said after the name
    std::fprintf(stderr, "refusal does not say what is wrong: '%s'\n", e.what());
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* dir = std::getenv("SPLINERL_FUZZ_SEEDS");
  if (dir == nullptr) return 0;
  auto& all = targets();
  for (size_t i = 0; i < all.size(); ++i) {
    Target& t = all[i];
    write_bytes(fs::path(dir) / t.name, std::string(1, static_cast<char>(i)) + t.reference);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  auto& all = targets();
  Target& t = all[(data[0] & 3) % all.size()];
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if ((data[0] & 4) == 0) {
    // A file that passes the checksum reaches LibTorch's archive reader. Its TorchScript
    // parser crashes on some damaged type definitions (a SEGV in
    // ScriptTypeParser::parseClassConstant, LibTorch 1.13: docs/reliability.md, "Fuzzing"),
    // which no code of ours can prevent, and damage that random corruption would make is
    // refused by the checksum before it gets there. So in this mode the archive's layout
    // (its code entries and zip directory) stays as LibTorch wrote it, and what the fuzzer
    // changes is the pickled values and the tensors' bytes: what our loading code reads
    // (LibTorch does not check the entries' CRC-32, so they need not match).
    if (!same_layout(bytes, t)) return -1;  // not kept in the corpus
    bytes += splinerl::checkpoint_trailer(bytes.size(), splinerl::hash_bytes(bytes.data(), bytes.size()));
  }
  const fs::path file = t.run_dir / "checkpoints" / "latest.pt";
  write_bytes(file, bytes);
  try {
    st::restore_checkpoint(file, t.config, *t.agent, *t.env);
    // Accepted: the run must be able to go on from it.
    t.env->reset();
  } catch (const std::exception& e) {
    check_names_file(e, file);
  }
  try {
    st::LoadedRun run = st::load_run(t.run_dir.string());
  } catch (const std::exception& e) {
    check_names_file(e, file);
  }
  return 0;
}
