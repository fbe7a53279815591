// _ige: the engine's vector envs for Python. One VecEnvHandle owns an Executor and one scene's
// VecEnv from the registry; its step runs the whole batch in one C++ call with the GIL released,
// and its buffers reach Python as numpy views of the engine's own memory (no copy per step: the
// same memory every step, overwritten by the next one). The Gymnasium layer is pure Python
// (python/ige/*.py).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "runner/metrics.hpp"
#include "runner/record.hpp"
#include "runner/training.hpp"
#include "runner/version.hpp"
#include "scenes/registry.hpp"
#include "trainers/checkpoint.hpp"
#ifdef IGE_PY_RENDER
#include "systems/render/renderer.hpp"
#include "systems/render/video.hpp"
#include "systems/render/view.hpp"
#endif

namespace py = pybind11;

namespace {
using namespace ige;

class VecEnvHandle {
 public:
  VecEnvHandle(const std::string& scene, const std::map<std::string, std::string>& args,
               int num_envs, int threads) {
    if (num_envs < 1)
      throw UsageError("num_envs must be at least 1, got " + std::to_string(num_envs));
    if (threads < 1) throw UsageError("threads must be at least 1, got " + std::to_string(threads));
    exec_ = std::make_unique<Executor>(threads);
    env_ = make_env(scene, args, num_envs, *exec_);
    actions_.assign(static_cast<size_t>(num_envs), 0);
    ret_.assign(static_cast<size_t>(num_envs), 0.0);
    last_ret_.assign(static_cast<size_t>(num_envs), 0.0);
    success_.assign(static_cast<size_t>(num_envs), 0);
  }

  VecEnv& env() { return *env_; }
  const VecEnv& env() const { return *env_; }

  void reset(const std::vector<uint64_t>& seeds) {
    if (seeds.size() != static_cast<size_t>(env_->num_envs()))
      throw UsageError("reset: " + std::to_string(seeds.size()) + " seeds for " +
                       std::to_string(env_->num_envs()) + " envs; give one per env");
    py::gil_scoped_release release;
    env_->reset_each(seeds);
    std::fill(ret_.begin(), ret_.end(), 0.0);
    std::fill(success_.begin(), success_.end(), uint8_t{0});
    had_ended_ = false;
  }

  void reset_next(int env) {
    env_->reset_next(env);
    ret_[static_cast<size_t>(env)] = 0;
  }

  /// Actions from any integer numpy array of num_envs values. Returns how many episodes ended in
  /// this step (their returns: last_return).
  int step(const py::array& actions) {
    const char kind = actions.dtype().kind();
    if (kind != 'i' && kind != 'u' && kind != 'b')
      throw py::type_error("step: actions must be an integer array, got dtype " +
                           std::string(py::str(actions.dtype())));
    const size_t n = static_cast<size_t>(env_->num_envs());
    if (static_cast<size_t>(actions.size()) != n)
      throw UsageError("step: " + std::to_string(actions.size()) + " actions for " +
                       std::to_string(n) + " envs; give one per env");
    auto a = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(actions);
    if (!a) throw py::type_error("step: actions must be an integer array");
    const int64_t* p = a.data();
    const int64_t limit = env_->action_space().n;
    // Checked and narrowed in one branch-free pass (it vectorises); the message after it.
    uint64_t bad = 0;
    for (size_t i = 0; i < n; ++i) {
      bad |= static_cast<uint64_t>(static_cast<uint64_t>(p[i]) >= static_cast<uint64_t>(limit));
      actions_[i] = static_cast<int32_t>(p[i]);
    }
    if (bad)
      for (size_t i = 0; i < n; ++i)
        if (p[i] < 0 || p[i] >= limit)
          throw UsageError("step: action " + std::to_string(p[i]) + " of env " + std::to_string(i) +
                           " is outside Discrete(" + std::to_string(limit) + ")");
    py::gil_scoped_release release;
    env_->step(actions_);
    // Episode returns, kept here so the Python side does no per-step work over the batch: one
    // branch-free pass over every env, a second only over the step's ended episodes.
    const auto r = env_->rewards();
    const auto te = env_->terminated();
    const auto tr = env_->truncated();
    int ended = 0;
    for (size_t i = 0; i < n; ++i) {
      ret_[i] += r[i];
      ended += te[i] | tr[i];
    }
    if (had_ended_) std::fill(success_.begin(), success_.end(), uint8_t{0});
    had_ended_ = ended > 0;
    if (ended)
      for (size_t i = 0; i < n; ++i)
        if (te[i] | tr[i]) {
          last_ret_[i] = ret_[i];
          ret_[i] = 0;
          success_[i] = env_->is_success(static_cast<int>(i), last_ret_[i]) ? 1 : 0;
        }
    return ended;
  }

  /// Env `env`'s current state drawn with the OSMesa renderer (the scene's default view, as
  /// `ige render`'s frames): height x width x 3 RGB, top row first.
  py::array_t<uint8_t> render(int env, int width, int height) {
    if (env < 0 || env >= env_->num_envs())
      throw UsageError("render: env " + std::to_string(env) + " out of range [0, " +
                       std::to_string(env_->num_envs()) + ")");
#ifdef IGE_PY_RENDER
    const SceneGeometry* g = &require<SceneGeometry>(*env_, "render");
    if (!renderer_ || renderer_->width() != width || renderer_->height() != height) {
      render::check_frame_size(width, height);
      renderer_ = std::make_unique<render::Renderer>(width, height);
    }
    shapes_.clear();
    g->visual_shapes(env, shapes_);
    render::View view = render::default_view(
        shapes_, static_cast<float>(width) / static_cast<float>(height), height);
    shapes_.insert(shapes_.end(), view.backdrop.begin(), view.backdrop.end());
    renderer_->draw(shapes_, view.camera, view.lighting);
    py::array_t<uint8_t> out({height, width, 3});
    auto o = out.mutable_unchecked<3>();
    const uint8_t* rgba = renderer_->rgba();
    for (int y = 0; y < height; ++y) {
      const uint8_t* row = rgba + static_cast<size_t>(height - 1 - y) * width * 4;  // bottom-up
      for (int x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c) o(y, x, c) = row[x * 4 + c];
    }
    return out;
#else
    (void)width;
    (void)height;
    throw UsageError("render: this build has no renderer (OSMesa)");
#endif
  }

  /// The C++ side of bench/python_bench.py, in this process on this env: `steps` steps in a C++
  /// loop over the rows of `batches` (int32, batches x num_envs, cycled), the GIL released and no
  /// per-step work beyond VecEnv::step (what `ige bench deepsea` times). Returns the seconds.
  /// The episode returns behind last_return are not kept meanwhile: reset before stepping again.
  double cpp_loop(const py::array_t<int32_t, py::array::c_style>& batches, int steps) {
    const size_t n = static_cast<size_t>(env_->num_envs());
    if (batches.ndim() != 2 || static_cast<size_t>(batches.shape(1)) != n || batches.shape(0) < 1)
      throw UsageError("cpp_loop: batches must be an int32 array of shape (k, " +
                       std::to_string(n) + ")");
    for (py::ssize_t i = 0; i < batches.size(); ++i)
      if (batches.data()[i] < 0 || batches.data()[i] >= env_->action_space().n)
        throw UsageError("cpp_loop: action " + std::to_string(batches.data()[i]) +
                         " is outside Discrete(" + std::to_string(env_->action_space().n) + ")");
    const int32_t* p = batches.data();
    const size_t k = static_cast<size_t>(batches.shape(0));
    py::gil_scoped_release release;
    auto t0 = std::chrono::steady_clock::now();
    for (int s = 0; s < steps; ++s)
      env_->step(std::span<const int32_t>(p + (static_cast<size_t>(s) % k) * n, n));
    auto t1 = std::chrono::steady_clock::now();
    had_ended_ = true;  // the returns were not kept: the next step clears success_
    return std::chrono::duration<double>(t1 - t0).count();
  }

  /// The return of env's episode that ended last (in the last step, when it ended there).
  double last_return(int env) const {
    return last_ret_.at(static_cast<size_t>(env));
  }

 private:
  std::unique_ptr<Executor> exec_;
  std::unique_ptr<VecEnv> env_;
  std::vector<int32_t> actions_;
  std::vector<double> ret_, last_ret_;
  bool had_ended_ = false;  // success_ may hold a nonzero entry from the last step
#ifdef IGE_PY_RENDER
  std::unique_ptr<render::Renderer> renderer_;
  std::vector<ShapeInstance> shapes_;
#endif

 public:
  /// Per env: the episode that ended in the last step reached the goal (0 where none ended).
  std::vector<uint8_t> success_;
};

/// A read-only numpy view of `data` with `shape`, kept alive by (and keeping alive) `owner`.
template <class T>
py::array view(py::handle owner, const T* data, std::vector<py::ssize_t> shape,
               const py::dtype& dtype) {
  std::vector<py::ssize_t> strides(shape.size());
  py::ssize_t s = static_cast<py::ssize_t>(sizeof(T));
  for (size_t k = shape.size(); k-- > 0;) {
    strides[k] = s;
    s *= shape[k];
  }
  py::array a(dtype, shape, strides, data, owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

std::vector<py::ssize_t> obs_shape(const VecEnv& env) {
  std::vector<py::ssize_t> shape = {env.num_envs()};
  for (int d : env.observation_space().shape) shape.push_back(d);
  return shape;
}

py::dict space_dict(const Space& s) {
  py::dict d;
  d["kind"] = s.kind == Space::Kind::kDiscrete ? "discrete" : "box";
  d["shape"] = s.shape;
  d["n"] = s.n;
  d["low"] = s.low;
  d["high"] = s.high;
  d["labels"] = s.labels;
  return d;
}

// A JSON value as the Python object json.loads gives.
py::object to_python(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

// ige.train's run: the run library in this process, the GIL released while it trains. Python's
// callbacks run with the GIL held on this thread; after every update the pending signals are
// checked (PyErr_CheckSignals: Ctrl-C's KeyboardInterrupt), and a Python exception, from a
// signal or a callback, stops the run at that update's boundary (resumable) and is raised
// once the summary is written.
py::object train_run(const std::string& scene, const std::map<std::string, std::string>& keys,
                     const std::string& out, const std::string& resume, int threads, bool force,
                     py::object progress, py::object on_update) {
  run::RunSpec spec;
  if (!resume.empty()) {
    spec = run::resume_spec(resume, threads);
  } else {
    spec = run::resolve(run::request_from_keys(scene, keys));
    spec.out = out;
    run::claim_run_folder(out, force);
  }
  std::unique_ptr<py::error_already_set> error;  // the first Python exception, raised at the end
  bool stop = false;
  auto guarded = [&](const std::function<void()>& f) {
    if (error) return;
    py::gil_scoped_acquire gil;
    try {
      f();
    } catch (py::error_already_set& e) {
      error = std::make_unique<py::error_already_set>(std::move(e));
      stop = true;
    }
  };
  run::RunCallbacks cb;
  cb.on_progress = [&](int64_t, int64_t) {
    guarded([] {
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    });
  };
  if (!progress.is_none())
    cb.on_eval = [&](const train::MetricsRow& r) {
      guarded([&] { progress(to_python(run::metrics_json(r))); });
    };
  if (!on_update.is_none())
    cb.on_update = [&](const train::UpdateStats& u) {
      guarded([&] { on_update(to_python(run::update_json(u))); });
    };
  cb.stop_requested = [&] { return stop; };
  nlohmann::json summary;
  {
    py::gil_scoped_release release;
    summary = run::run_training(spec, cb);
  }
  summary["out"] = spec.out;
  if (error) {
    if (summary.value("interrupted", false) && summary["resume"].is_string())
      PySys_WriteStderr(
          "ige.train: stopped at %lld env steps; resume with ige.train(resume=%s) "
          "or `%s`\n",
          static_cast<long long>(summary.value("env_steps", int64_t{0})),
          py::repr(py::str(spec.out)).cast<std::string>().c_str(),
          summary["resume"].get<std::string>().c_str());
    error->restore();
    throw py::error_already_set();
  }
  return to_python(summary);
}

// Observations from Python as [rows x obs_dim] floats: one observation (1-D) or a batch (2-D).
py::array_t<float, py::array::c_style | py::array::forcecast> policy_rows(
    const train::CheckpointPolicy& p, const py::array& obs, int& rows) {
  auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(obs);
  if (!a) throw py::type_error("observations must be a numeric array");
  const int d = p.obs_dim();
  const bool single = a.ndim() == 1;
  if (!(a.ndim() == 1 && a.shape(0) == d) && !(a.ndim() == 2 && a.shape(1) == d))
    throw UsageError("observations: expected shape (" + std::to_string(d) + ",) or (N, " +
                     std::to_string(d) + "), got " + std::string(py::str(obs.attr("shape"))));
  rows = single ? 1 : static_cast<int>(a.shape(0));
  return a;
}

}  // namespace

PYBIND11_MODULE(_ige, m) {
  m.doc() = "The ige engine's vector envs (see the ige package for the Gymnasium API)";
  // A UsageError is the user's to fix: a ValueError naming what to change.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ige::UsageError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  m.def("scene_names", &ige::scene_names, "The scenes of this build");
#ifdef IGE_PY_RENDER
  // Video files from Python frames (ige.record): the writer `ige render --video` uses.
  struct PyVideo {
    std::unique_ptr<render::VideoWriter> w;
    int width, height;
  };
  py::class_<PyVideo>(m, "VideoWriter")
      .def(py::init([](const std::string& path, int width, int height, double fps) {
             return PyVideo{std::make_unique<render::VideoWriter>(path, width, height, fps, "path"),
                            width, height};
           }),
           py::arg("path"), py::arg("width"), py::arg("height"), py::arg("fps"))
      .def(
          "add",
          [](PyVideo& v, py::array_t<uint8_t, py::array::c_style | py::array::forcecast> frame) {
            if (frame.ndim() != 3 || (frame.shape(2) != 3 && frame.shape(2) != 4) ||
                frame.shape(0) != v.height || frame.shape(1) != v.width)
              throw UsageError("VideoWriter.add: a frame must be " + std::to_string(v.height) +
                               " x " + std::to_string(v.width) +
                               " x 3 (or 4) uint8, the writer's size");
            const py::ssize_t n = frame.shape(0) * frame.shape(1), c = frame.shape(2);
            std::vector<uint8_t> rgba(static_cast<size_t>(n * 4), 255);
            const uint8_t* src = frame.data();
            for (py::ssize_t i = 0; i < n; ++i)
              for (py::ssize_t k = 0; k < c; ++k)
                rgba[static_cast<size_t>(i * 4 + k)] = src[i * c + k];
            py::gil_scoped_release release;
            v.w->add(rgba.data(), false);
          },
          py::arg("frame"), "Appends one frame (height x width x 3 or 4 uint8, rows top-down)")
      .def(
          "finish", [](PyVideo& v) { v.w->finish(); },
          "Flushes the encoder and renames the file into place (before it, the file is absent)")
      .def_property_readonly("frames", [](const PyVideo& v) { return v.w->frames(); })
      .def_property_readonly("encoder", [](const PyVideo& v) { return v.w->encoder(); });
  m.def(
      "read_video",
      [](const std::string& path) {
        const render::DecodedVideo v = render::read_video(path);
        py::dict d;
        d["width"] = v.width;
        d["height"] = v.height;
        d["frames"] = v.frames;
        d["fps"] = v.fps;
        d["codec"] = v.codec;
        return d;
      },
      py::arg("path"), "A video file as libavformat decodes it: width, height, frames, fps, codec");
#endif
  m.def("version", [] { return std::string(ige::run::version()); });
  m.def("git_commit", [] { return std::string(ige::run::git_commit()); });
  m.def("train", &train_run, py::arg("scene"), py::arg("keys"), py::arg("out"), py::arg("resume"),
        py::arg("threads"), py::arg("force"), py::arg("progress"), py::arg("on_update"),
        "One training run of the run library (runner/training.hpp) in this process");
  py::class_<ige::train::CheckpointPolicy>(m, "CheckpointPolicy")
      .def_static("load", &ige::train::CheckpointPolicy::load, py::arg("path"))
      .def_property_readonly("obs_dim", &ige::train::CheckpointPolicy::obs_dim)
      .def_property_readonly("num_actions", &ige::train::CheckpointPolicy::num_actions)
      .def_property_readonly("info",
                             [](const ige::train::CheckpointPolicy& p) {
                               const auto& i = p.info();
                               py::dict d;
                               d["scene"] = i.scene;
                               d["variant"] = i.variant;
                               d["method"] = i.method;
                               d["action_names"] = i.action_names;
                               d["env_steps"] = i.env_steps;
                               return d;
                             })
      .def(
          "act",
          [](ige::train::CheckpointPolicy& p, const py::array& obs) {
            int rows = 0;
            auto a = policy_rows(p, obs, rows);
            py::array_t<int32_t> out(rows);
            p.act(std::span<const float>(a.data(), static_cast<size_t>(a.size())), rows,
                  std::span<int32_t>(out.mutable_data(), static_cast<size_t>(rows)));
            return out;
          },
          py::arg("obs"), "Greedy actions (argmax, first maximum on ties), one per row")
      .def(
          "probabilities",
          [](ige::train::CheckpointPolicy& p, const py::array& obs) {
            int rows = 0;
            auto a = policy_rows(p, obs, rows);
            py::array_t<float> out({rows, p.num_actions()});
            p.probabilities(std::span<const float>(a.data(), static_cast<size_t>(a.size())), rows,
                            std::span<float>(out.mutable_data(), static_cast<size_t>(out.size())));
            return out;
          },
          py::arg("obs"), "softmax(logits) per row: [rows x num_actions]");
  m.def(
      "scene_flags",
      [](const std::string& scene) {
        std::map<std::string, std::pair<std::string, std::string>> out;
        for (const auto& f : ige::scene_info(scene).flags) out[f.name] = {f.help, f.default_value};
        return out;
      },
      "A scene's flags: name -> (help, default)");

  py::class_<VecEnvHandle>(m, "VecEnvHandle")
      .def(py::init<const std::string&, const std::map<std::string, std::string>&, int, int>(),
           py::arg("scene"), py::arg("args"), py::arg("num_envs"), py::arg("threads"))
      .def_property_readonly("num_envs", [](const VecEnvHandle& h) { return h.env().num_envs(); })
      .def_property_readonly(
          "observation_space",
          [](const VecEnvHandle& h) { return space_dict(h.env().observation_space()); })
      .def_property_readonly(
          "action_space", [](const VecEnvHandle& h) { return space_dict(h.env().action_space()); })
      .def_property_readonly("scene", [](const VecEnvHandle& h) { return h.env().task().scene; })
      .def_property_readonly("variant",
                             [](const VecEnvHandle& h) { return h.env().task().variant; })
      .def_property_readonly("goal", [](const VecEnvHandle& h) { return h.env().task().goal; })
      .def_property_readonly("max_episode_steps",
                             [](const VecEnvHandle& h) { return h.env().task().max_episode_steps; })
      .def("reset", &VecEnvHandle::reset, py::arg("seeds"),
           "Starts env i from seeds[i] (as a one-env instance seeded seeds[i])")
      .def("reset_next", &VecEnvHandle::reset_next, py::arg("env"),
           "Starts env's next episode from its own stream (as the automatic reset)")
      .def("step", &VecEnvHandle::step, py::arg("actions"),
           "One step of every env, the GIL released; finished envs reset in the same step")
      .def("observations",
           [](py::object self) {
             const VecEnv& e = self.cast<VecEnvHandle&>().env();
             return view(self, e.observations().data(), obs_shape(e), py::dtype::of<float>());
           })
      .def("final_observations",
           [](py::object self) {
             const VecEnv& e = self.cast<VecEnvHandle&>().env();
             return view(self, e.final_observations().data(), obs_shape(e), py::dtype::of<float>());
           })
      .def("rewards",
           [](py::object self) {
             const VecEnv& e = self.cast<VecEnvHandle&>().env();
             return view(self, e.rewards().data(), {e.num_envs()}, py::dtype::of<float>());
           })
      .def("terminated",
           [](py::object self) {
             const VecEnv& e = self.cast<VecEnvHandle&>().env();
             return view(self, e.terminated().data(), {e.num_envs()}, py::dtype("bool"));
           })
      .def("truncated",
           [](py::object self) {
             const VecEnv& e = self.cast<VecEnvHandle&>().env();
             return view(self, e.truncated().data(), {e.num_envs()}, py::dtype("bool"));
           })
      .def("cpp_loop", &VecEnvHandle::cpp_loop, py::arg("batches"), py::arg("steps"),
           "Seconds for `steps` VecEnv steps in a C++ loop over batches' rows (the bench's C++ "
           "side)")
      .def("last_return", &VecEnvHandle::last_return, py::arg("env"))
      .def("render", &VecEnvHandle::render, py::arg("env"), py::arg("width"), py::arg("height"),
           "Env's current state as an RGB frame (OSMesa), height x width x 3")
      .def("successes",
           [](py::object self) {
             const VecEnvHandle& h = self.cast<VecEnvHandle&>();
             return view(self, h.success_.data(), {h.env().num_envs()}, py::dtype("bool"));
           })
      .def("is_success",
           [](const VecEnvHandle& h, int env, double ret) { return h.env().is_success(env, ret); })
      .def(
          "progress", [](const VecEnvHandle& h, int env) { return h.env().progress(env); },
          py::arg("env"),
          "The share of the task's sub-goals env's episode reached (right after it ended; NaN "
          "for a scene without it)")
      .def("normalized_return",
           [](const VecEnvHandle& h, double ret) { return h.env().normalized_return(ret); })
      .def("state_text",
           [](const VecEnvHandle& h, int env) {
             return require<StateTexts>(h.env(), "state_text").state_text(env);
           })
      .def("state_hash", [](const VecEnvHandle& h) { return h.env().state_hash(); });
}
