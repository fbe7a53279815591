// The OpenAI-compatible chat-completions backend, on libcurl (one easy handle per worker thread).
#include <curl/curl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "engine/error.hpp"
#include "systems/llm/rater.hpp"
#include "systems/llm/reply.hpp"

namespace ige::llm {
namespace {

size_t on_body(char* data, size_t size, size_t n, void* user) {
  static_cast<std::string*>(user)->append(data, size * n);
  return size * n;
}

// Collects the Retry-After header (seconds form) of a 429.
size_t on_header(char* data, size_t size, size_t n, void* user) {
  std::string line(data, size * n);
  std::string lower = line;
  std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
  if (lower.rfind("retry-after:", 0) == 0) {
    try {
      *static_cast<double*>(user) = std::stod(line.substr(12));
    } catch (...) {
      // An HTTP-date Retry-After is rare for these servers; the backoff applies instead.
    }
  }
  return size * n;
}

// The scheme and host of a URL, by libcurl's own parser (the one that will send the request);
// an IPv6 host keeps its brackets. Both empty when libcurl cannot parse it.
struct UrlParts {
  std::string scheme, host;
};
UrlParts url_parts(const std::string& url) {
  UrlParts u;
  CURLU* h = curl_url();
  if (h && curl_url_set(h, CURLUPART_URL, url.c_str(), 0) == CURLUE_OK) {
    char* part = nullptr;
    if (curl_url_get(h, CURLUPART_SCHEME, &part, 0) == CURLUE_OK) u.scheme = part;
    curl_free(part);
    part = nullptr;
    if (curl_url_get(h, CURLUPART_HOST, &part, 0) == CURLUE_OK) u.host = part;
    curl_free(part);
  }
  curl_url_cleanup(h);
  std::transform(u.host.begin(), u.host.end(), u.host.begin(), ::tolower);
  return u;
}

bool loopback_host(const std::string& h) {
  return h == "localhost" || h == "[::1]" || h.rfind("127.", 0) == 0;
}

// Failures of TLS itself: the certificate, its CA file or the handshake. Retrying cannot help.
bool tls_failure(CURLcode rc) {
  return rc == CURLE_PEER_FAILED_VERIFICATION || rc == CURLE_SSL_CACERT_BADFILE ||
         rc == CURLE_SSL_CONNECT_ERROR || rc == CURLE_SSL_CERTPROBLEM;
}

class OpenAiRater final : public Rater {
 public:
  explicit OpenAiRater(OpenAiOptions o) : o_(std::move(o)) {
    static std::once_flag once;
    std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
    while (!o_.base_url.empty() && o_.base_url.back() == '/') o_.base_url.pop_back();
    url_ = o_.base_url + "/chat/completions";
  }
  std::string backend() const override { return "openai"; }
  std::string model() const override {
    char t[32];
    std::snprintf(t, sizeof t, "/t%g", o_.temperature);
    std::string m = o_.model;
    m.append(t);
    return m;
  }

  void rate(std::span<const RateRequest> requests, const std::vector<std::string>& actions,
            std::span<RateReply> out, const ReplyCallback& on_reply) override {
    std::atomic<size_t> next{0};
    std::mutex done;
    std::exception_ptr failure;
    auto worker = [&] {
      CURL* curl = curl_easy_init();
      for (size_t i = next++; i < requests.size(); i = next++) {
        try {
          out[i] = rate_one(curl, requests[i], actions);
        } catch (...) {  // a failure no retry can mend: stop every worker, report it once
          std::lock_guard<std::mutex> lock(done);
          if (!failure) failure = std::current_exception();
          next = requests.size();
          break;
        }
        if (on_reply) {
          std::lock_guard<std::mutex> lock(done);
          try {
            on_reply(i, out[i]);
          } catch (...) {
            if (!failure) failure = std::current_exception();
          }
        }
      }
      curl_easy_cleanup(curl);
    };
    size_t n =
        std::min<size_t>(requests.size(), static_cast<size_t>(std::max(1, o_.max_in_flight)));
    std::vector<std::thread> pool;
    for (size_t t = 1; t < n; ++t) pool.emplace_back(worker);
    if (n > 0) worker();
    for (auto& t : pool) t.join();
    if (failure) std::rethrow_exception(failure);
  }

 private:
  RateReply rate_one(CURL* curl, const RateRequest& req, const std::vector<std::string>& actions) {
    nlohmann::json body{{"model", o_.model},
                        {"temperature", o_.temperature},
                        {"messages",
                         {{{"role", "system"}, {"content", req.system}},
                          {{"role", "user"}, {"content", req.user}}}}};
    const std::string payload = body.dump();
    const std::string auth = "Authorization: Bearer " + o_.api_key;
    RateReply r;
    double delay = o_.backoff_s;
    for (int attempt = 0; attempt <= o_.max_retries; ++attempt) {
      r.attempts = attempt + 1;
      std::string resp;
      double retry_after = -1;
      curl_slist* headers = nullptr;
      headers = curl_slist_append(headers, "Content-Type: application/json");
      headers = curl_slist_append(headers, auth.c_str());
      curl_easy_reset(curl);
      curl_easy_setopt(curl, CURLOPT_URL, url_.c_str());
      curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
      curl_easy_setopt(curl, CURLOPT_POSTFIELDS, payload.c_str());
      curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE, static_cast<long>(payload.size()));
      curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, on_body);
      curl_easy_setopt(curl, CURLOPT_WRITEDATA, &resp);
      curl_easy_setopt(curl, CURLOPT_HEADERFUNCTION, on_header);
      curl_easy_setopt(curl, CURLOPT_HEADERDATA, &retry_after);
      curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, static_cast<long>(o_.timeout_s * 1000));
      curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS,
                       static_cast<long>(std::min(o_.timeout_s, 10.0) * 1000));
      curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
      // Only the two schemes, no redirects (the key goes to the URL given and nowhere else),
      // certificate and host name checked (libcurl's defaults, stated).
      curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
      curl_easy_setopt(curl, CURLOPT_FOLLOWLOCATION, 0L);
      curl_easy_setopt(curl, CURLOPT_SSL_VERIFYPEER, 1L);
      curl_easy_setopt(curl, CURLOPT_SSL_VERIFYHOST, 2L);
      if (!o_.ca_file.empty()) curl_easy_setopt(curl, CURLOPT_CAINFO, o_.ca_file.c_str());
      CURLcode rc = curl_easy_perform(curl);
      long status = 0;
      curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &status);
      curl_slist_free_all(headers);

      bool retry = true;
      double wait = delay;
      if (tls_failure(rc))
        throw UsageError("--llm-url " + o_.base_url + ": TLS failed (" + curl_easy_strerror(rc) +
                         "): the server's certificate was not accepted; give the CA that "
                         "signed it with --llm-ca-file PEM, or check the host name");
      if (rc != CURLE_OK) {
        r.error = std::string("request to ") + url_ + " failed: " + curl_easy_strerror(rc);
      } else if (status == 429) {
        r.error = "HTTP 429 (rate limited) from " + url_;
        if (retry_after >= 0) wait = retry_after;
      } else if (status >= 500) {
        r.error = "HTTP " + std::to_string(status) + " from " + url_;
      } else if (status != 200) {
        // 4xx other than 429: the request itself is wrong (key, model, URL); retrying won't help.
        r.error = "HTTP " + std::to_string(status) + " from " + url_ + ": " + resp.substr(0, 200);
        retry = false;
      } else {
        nlohmann::json j = nlohmann::json::parse(resp, nullptr, false);
        std::string content;
        if (!j.is_discarded() && j.contains("choices") && j["choices"].is_array() &&
            !j["choices"].empty() && j["choices"][0].contains("message") &&
            j["choices"][0]["message"].contains("content") &&
            j["choices"][0]["message"]["content"].is_string())
          content = j["choices"][0]["message"]["content"].get<std::string>();
        else
          r.error = "not a chat-completions response from " + url_;
        if (r.error.empty() || !content.empty()) {
          r.text = content;
          ParsedReply p = parse_reply(content, actions);
          if (p.ok) {
            r.ok = true;
            r.ratings = std::move(p.ratings);
            r.error.clear();
            return r;
          }
          r.error = "invalid reply: " + p.error;
        }
      }
      if (!retry || attempt == o_.max_retries) break;
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(wait, o_.max_backoff_s)));
      delay = std::min(delay * 2, o_.max_backoff_s);
    }
    return r;
  }

  OpenAiOptions o_;
  std::string url_;
};

}  // namespace

std::unique_ptr<Rater> make_openai_rater(const OpenAiOptions& options) {
  if (options.base_url.empty())
    throw UsageError(
        "--llm-url: --llm openai needs the endpoint's base URL, e.g. "
        "http://127.0.0.1:8000/v1");
  if (options.api_key.empty())
    throw UsageError("OPENAI_API_KEY is not set: --llm openai needs the endpoint's key in it");
  if (options.model.empty()) throw UsageError("--llm-model: --llm openai needs a model name");
  const UrlParts u = url_parts(options.base_url);
  if ((u.scheme != "https" && u.scheme != "http") || u.host.empty())
    throw UsageError("--llm-url: '" + options.base_url +
                     "' is not an http:// or https:// URL with a host");
  if (u.scheme == "http" && !loopback_host(u.host))
    throw UsageError("--llm-url: http:// to " + u.host +
                     " would send the API key in clear text; use https:// (plain http is for a "
                     "loopback address: 127.0.0.1, ::1, localhost)");
  if (!options.ca_file.empty()) {
    if (u.scheme != "https") throw UsageError("--llm-ca-file: only for an https:// --llm-url");
    if (!std::ifstream(options.ca_file))
      throw UsageError("--llm-ca-file: cannot read '" + options.ca_file + "'");
  }
  return std::make_unique<OpenAiRater>(options);
}

}  // namespace ige::llm
