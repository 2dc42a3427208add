// `splinerl render`: renders one episode of a MuJoCo task offscreen (OSMesa, loaded at
// run time, with MuJoCo's mjr_* renderer) and encodes it with ffmpeg. The policy is
// uniform random, or with --run a trained run's evaluation policy (DDPG without noise, SAC's
// mean action) on the run's own task and options.
#include <dlfcn.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/envs/env.h"
#include "splinerl/envs/mujoco/mujoco_env.h"
#include "splinerl/envs/mujoco/noise.h"
#include "splinerl/train/trainer.h"

namespace splinerl::cli {
namespace {



using OSMesaContextT = void*;
using CreateContextExtFn = OSMesaContextT (*)(unsigned format, int depth, int stencil, int accum, OSMesaContextT share);
using MakeCurrentFn = unsigned char (*)(OSMesaContextT ctx, void* buffer, unsigned type, int width, int height);
using DestroyContextFn = void (*)(OSMesaContextT ctx);
constexpr unsigned kOSMesaRGBA = 0x1908;    // OSMESA_RGBA == GL_RGBA
constexpr unsigned kGLUnsignedByte = 0x1401;

// An OSMesa context made current for the lifetime of the object.
class OffscreenGL {
 public:
  OffscreenGL(int width, int height) : buffer_(static_cast<size_t>(width) * height * 4) {
    lib_ = dlopen("libOSMesa.so.8", RTLD_NOW | RTLD_GLOBAL);
    if (!lib_) lib_ = dlopen("libOSMesa.so", RTLD_NOW | RTLD_GLOBAL);
    if (!lib_) {
      throw std::runtime_error(std::string("render: cannot load OSMesa (install libosmesa6): ") + dlerror());
    }
    auto create = reinterpret_cast<CreateContextExtFn>(dlsym(lib_, "OSMesaCreateContextExt"));
    make_current_ = reinterpret_cast<MakeCurrentFn>(dlsym(lib_, "OSMesaMakeCurrent"));
    destroy_ = reinterpret_cast<DestroyContextFn>(dlsym(lib_, "OSMesaDestroyContext"));
    if (!create || !make_current_ || !destroy_) throw std::runtime_error("render: OSMesa lacks its API");
    ctx_ = create(kOSMesaRGBA, 24, 8, 0, nullptr);
    if (!ctx_) throw std::runtime_error("render: OSMesaCreateContextExt failed");
    if (!make_current_(ctx_, buffer_.data(), kGLUnsignedByte, width, height)) {
      destroy_(ctx_);
      ctx_ = nullptr;
      throw std::runtime_error("render: OSMesaMakeCurrent failed");
    }
  }
  ~OffscreenGL() {
    if (!ctx_) return;
    // Unbound before it is destroyed. (OSMesa itself still keeps 480 bytes of the
    // framebuffer OSMesaMakeCurrent made, unbound or not; tests/lsan.supp.)
    make_current_(nullptr, nullptr, 0, 0, 0);
    destroy_(ctx_);
  }
  OffscreenGL(const OffscreenGL&) = delete;
  OffscreenGL& operator=(const OffscreenGL&) = delete;

 private:
  void* lib_ = nullptr;
  OSMesaContextT ctx_ = nullptr;
  MakeCurrentFn make_current_ = nullptr;
  DestroyContextFn destroy_ = nullptr;
  std::vector<unsigned char> buffer_;
};

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct RenderSettings {
  int width = 640;
  int height = 480;
  double fps = 0.0;  // 0: one frame per env step (1 / dt)
  int max_steps = 1000;
  std::uint64_t seed = 0;
};

// Renders one episode of `env` under a uniform random policy to `out` (via ffmpeg).
// Returns the number of frames written.
// `policy` maps an observation to an action; empty: uniformly random actions.
using Policy = std::function<envs::Action(const envs::Observation&)>;

int render_episode(envs::Env& env, envs::mujoco::MujocoEnv& sim,
                   const std::string& out, const RenderSettings& s, const Policy& policy = {}) {
  OffscreenGL gl(s.width, s.height);
  // A private copy of the model whose offscreen buffer fits the requested size.
  mjModel* m = mj_copyModel(nullptr, sim.model());
  m->vis.global.offwidth = std::max(m->vis.global.offwidth, s.width);
  m->vis.global.offheight = std::max(m->vis.global.offheight, s.height);
  mjvScene scn;
  mjvCamera cam;
  mjvOption opt;
  mjrContext con;
  mjv_defaultScene(&scn);
  mjv_defaultCamera(&cam);
  mjv_defaultOption(&opt);
  mjr_defaultContext(&con);
  mjv_makeScene(m, &scn, 2000);
  mjr_makeContext(m, &con, mjFONTSCALE_100);
  struct Cleanup {
    mjModel* m; mjvScene* scn; mjrContext* con;
    ~Cleanup() { mjr_freeContext(con); mjv_freeScene(scn); mj_deleteModel(m); }
  } cleanup{m, &scn, &con};
  mjr_setBuffer(mjFB_OFFSCREEN, &con);
  if (con.currentBuffer != mjFB_OFFSCREEN) throw std::runtime_error("render: no offscreen framebuffer");
  if (m->ncam > 0) {
    cam.type = mjCAMERA_FIXED;
    cam.fixedcamid = 0;
  } else {
    cam.distance = 2.0 * m->stat.extent;
  }
  const double fps = s.fps > 0 ? s.fps : 1.0 / sim.dt();
  const std::string cmd = "ffmpeg -y -loglevel error -f rawvideo -pix_fmt rgb24 -s " +
                          std::to_string(s.width) + "x" + std::to_string(s.height) + " -r " +
                          std::to_string(fps) + " -i - -vf vflip -pix_fmt yuv420p " + shell_quote(out);
  std::signal(SIGPIPE, SIG_IGN);  // a dead ffmpeg must give an error, not kill the process
  FILE* pipe = popen(cmd.c_str(), "w");
  if (!pipe) throw std::runtime_error("render: cannot start ffmpeg");
  std::vector<unsigned char> rgb(static_cast<size_t>(s.width) * s.height * 3);
  const mjrRect viewport{0, 0, s.width, s.height};
  int frames = 0;
  auto frame = [&] {
    mjv_updateScene(m, sim.data(), &opt, nullptr, &cam, mjCAT_ALL, &scn);
    mjr_render(viewport, &scn, &con);
    mjr_readPixels(rgb.data(), nullptr, viewport, &con);
    if (fwrite(rgb.data(), 1, rgb.size(), pipe) != rgb.size()) {
      pclose(pipe);
      throw std::runtime_error("render: ffmpeg stopped accepting frames (is ffmpeg installed?)");
    }
    ++frames;
  };
  std::mt19937_64 g(envs::mujoco::derive_seed(s.seed, 7));
  env.seed(s.seed);
  envs::Observation obs = env.reset();
  frame();
  const auto space = env.action_space();
  for (int k = 0; k < s.max_steps; ++k) {
    envs::Action a(space.n);
    if (policy) {
      a = policy(obs);
    } else {
      for (int i = 0; i < space.n; ++i) {
        a[i] = space.low[i] + (space.high[i] - space.low[i]) * (static_cast<double>(g() >> 11) * 0x1.0p-53);
      }
    }
    auto r = env.step(a);
    obs = std::move(r.observation);
    frame();
    if (r.done()) break;
  }
  const int status = pclose(pipe);
  if (status != 0) throw std::runtime_error("render: ffmpeg failed (exit status " + std::to_string(status) + ")");
  return frames;
}


struct RenderArgs {
  std::string env;
  std::string run;
  std::string checkpoint = "latest";
  std::string out;
  RenderSettings settings;
};

int run_render(const RenderArgs& args) {
  std::unique_ptr<envs::Env> env;
  Policy policy;
  std::optional<train::LoadedRun> run;
  if (!args.run.empty()) {
    run.emplace(train::load_run(args.run, args.checkpoint));
    if (!args.env.empty() && args.env != run->config.run.env) {
      throw std::runtime_error("render: --env " + args.env + " differs from the run's task " + run->config.run.env +
                               "; omit --env to render the run's own");
    }
    env = envs::make_env(run->config.run.env, run->config.env);
    run->agent->seed_evaluation(args.settings.seed);
    agents::Agent* agent = run->agent.get();
    policy = [agent](const envs::Observation& o) { return agent->act(o, agents::ActMode::Evaluate); };
    std::fprintf(stderr, "render: the evaluation policy of %s (%s checkpoint, episode %lld)\n", args.run.c_str(),
                 args.checkpoint.c_str(), static_cast<long long>(run->episode));
  } else {
    if (args.env.empty()) throw std::runtime_error("render: give --env (a MuJoCo task) or --run (a trained run)");
    env = envs::make_env(args.env);
  }
  const std::string task = run ? run->config.run.env : args.env;
  envs::mujoco::MujocoEnv* sim = nullptr;
  if (auto* noisy = dynamic_cast<envs::mujoco::NoisyEnv*>(env.get())) sim = &noisy->inner();
  if (!sim) sim = dynamic_cast<envs::mujoco::MujocoEnv*>(env.get());
  if (!sim) throw std::runtime_error("render: '" + task + "' is not a MuJoCo task");
  const int frames = render_episode(*env, *sim, args.out, args.settings, policy);
  std::fprintf(stderr, "render: wrote %d frames to %s\n", frames, args.out.c_str());
  return 0;
}

const RegisterCommand kRender{Command{
    "render", "Render an episode of a MuJoCo task to a video (OSMesa + ffmpeg)",
    [](CLI::App& sub) -> std::function<int()> {
      auto args = std::make_shared<RenderArgs>();
      sub.add_option("--env", args->env, "MuJoCo task name (with --run: the run's own, the default)");
      sub.add_option("--run", args->run, "Run directory: render its evaluation policy on its task");
      sub.add_option("--checkpoint", args->checkpoint, "With --run: latest, or best")
          ->check(CLI::IsMember({"latest", "best"}))
          ->capture_default_str();
      sub.add_option("--out", args->out, "Output video, e.g. episode.mp4")->required();
      sub.add_option("--steps", args->settings.max_steps, "Most env steps to render")
          ->check(CLI::Range(1, 100000))->capture_default_str();
      sub.add_option("--seed", args->settings.seed, "Seed of the env and of the policy's randomness")
          ->capture_default_str();
      sub.add_option("--width", args->settings.width, "Frame width")->check(CLI::Range(16, 4096))
          ->capture_default_str();
      sub.add_option("--height", args->settings.height, "Frame height")->check(CLI::Range(16, 4096))
          ->capture_default_str();
      sub.add_option("--fps", args->settings.fps, "Frames per second (0: real time, 1 / dt)")
          ->check(CLI::Range(0.0, 1000.0))->capture_default_str();
      return [args] { return run_render(*args); };
    }}};

}  // namespace
}  // namespace splinerl::cli
