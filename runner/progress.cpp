#include "runner/progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace ige::run {

std::string duration_text(double s) {
  if (!(s >= 0)) return "?";
  char buf[32];
  const long t = static_cast<long>(s + 0.5);
  if (t >= 3600)
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60)
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof buf, "%lds", t);
  return buf;
}

TerminalProgress::TerminalProgress(bool on, std::string label)
    : on_(on), tty_(::isatty(2) != 0), label_(std::move(label)) {}

void TerminalProgress::update(int64_t done, int64_t total, const char* unit) {
  if (!on_) return;
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  if (first_done_ < 0) first_done_ = done > 0 ? done - 1 : 0;
  if (!tty_) {
    // A log: a plain line every plain_every_s seconds, and at the end once one was printed.
    if (plain_every_s_ <= 0) return;
    const bool due = t - plain_last_ >= plain_every_s_ || (done >= total && plain_last_ > 0);
    if (!due) return;
    plain_last_ = t;
    const double rate = t > 0 ? static_cast<double>(done - first_done_) / t : 0;
    const double eta = rate > 0 ? static_cast<double>(total - done) / rate : -1;
    std::fprintf(stderr, "%s%lld/%lld %s, %s elapsed, ETA %s\n", label_.c_str(),
                 static_cast<long long>(done), static_cast<long long>(total), unit,
                 duration_text(t).c_str(), duration_text(eta).c_str());
    return;
  }
  if (t - last_draw_ < 0.2 && done < total) return;
  last_draw_ = t;
  const int width = 30;
  const double share = total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 1;
  std::string bar(static_cast<size_t>(width * share), '#');
  bar.resize(width, '.');
  // The rate of this process's work (a resumed run's earlier steps took no time here).
  const double rate = t > 0 ? static_cast<double>(done - first_done_) / t : 0;
  const double eta = rate > 0 ? static_cast<double>(total - done) / rate : -1;
  std::fprintf(stderr, "\r%s[%s] %5.1f%% %lld/%lld %s %.0f %s/s %s elapsed, ETA %s, eval %s   ",
               label_.c_str(), bar.c_str(), 100.0 * share, static_cast<long long>(done),
               static_cast<long long>(total), unit, rate, unit, duration_text(t).c_str(),
               duration_text(eta).c_str(),
               last_eval_ < 0 ? "-" : std::to_string(last_eval_).substr(0, 5).c_str());
  drawn_ = true;
  if (done >= total) close();
}

void TerminalProgress::eval(const train::MetricsRow& r) {
  last_eval_ = r.eval_return;
  if (!on_ || tty_) return;
  std::fprintf(stderr,
               "%ssteps=%lld wall_s=%.1f sps=%.0f eval_return=%.3f eval_success=%.3f "
               "eval_success_sample=%.3f train_return=%.3f w_i=%.3f llm_queries=%lld "
               "dict_size=%lld\n",
               label_.c_str(), static_cast<long long>(r.env_steps), r.wall_s, r.sps, r.eval_return,
               r.eval_success, r.eval_success_sample, r.train_return, r.w_i,
               static_cast<long long>(r.llm_queries), static_cast<long long>(r.dict_size));
}

void TerminalProgress::message(const std::string& m) {
  if (!on_) return;
  close();
  std::fprintf(stderr, "%s%s\n", label_.c_str(), m.c_str());
}

void TerminalProgress::close() {
  if (drawn_) std::fputc('\n', stderr);
  drawn_ = false;
}

RunCallbacks TerminalProgress::callbacks() {
  RunCallbacks cb;
  cb.on_progress = [this](int64_t d, int64_t t) { update(d, t); };
  cb.on_eval = [this](const train::MetricsRow& r) { eval(r); };
  cb.on_message = [this](const std::string& m) { message(m); };
  return cb;
}

}  // namespace ige::run
