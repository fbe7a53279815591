#include "runner/npz.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <zip.h>

#include <bit>
#include <cstring>
#include <filesystem>
#include <list>
#include <vector>

#include "engine/error.hpp"

namespace ige::run {
namespace {

// One .npy file (format 1.0): magic, header length, the header dict padded to 64 bytes, data.
std::string npy(const char* descr, const std::vector<size_t>& shape, const void* data,
                size_t bytes) {
  std::string dims;
  for (size_t d : shape) dims += std::to_string(d) + ",";
  if (shape.size() > 1) dims.pop_back();  // (3,) for one dimension, (3,4) for two, () for none
  std::string header =
      std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  const size_t prefix = 10;  // magic (6), version (2), header length (2)
  size_t total = prefix + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(1);
  out += static_cast<char>(0);
  const uint16_t len = static_cast<uint16_t>(header.size());
  out += static_cast<char>(len & 0xff);
  out += static_cast<char>(len >> 8);
  out += header;
  out.append(static_cast<const char*>(data), bytes);
  return out;
}

}  // namespace

void write_policy_npz(const std::string& path, const train::ActorCritic& ac) {
  static_assert(std::endian::native == std::endian::little, ".npz arrays are written '<'");
  // The archive's members, kept alive until zip_close reads them.
  std::list<std::pair<std::string, std::string>> files;
  auto add_mlp = [&](const std::string& name, const train::Mlp& m) {
    const std::vector<int>& s = m.sizes();
    const float* p = m.params().data();
    for (size_t l = 0; l + 1 < s.size(); ++l) {
      const size_t in = static_cast<size_t>(s[l]), out = static_cast<size_t>(s[l + 1]);
      files.emplace_back(name + "_w" + std::to_string(l) + ".npy",
                         npy("<f4", {in, out}, p, in * out * sizeof(float)));
      p += in * out;
      files.emplace_back(name + "_b" + std::to_string(l) + ".npy",
                         npy("<f4", {out}, p, out * sizeof(float)));
      p += out;
    }
  };
  add_mlp("actor", ac.actor);
  add_mlp("critic", ac.critic);
  const auto& mean = ac.obs_rms.mean();
  const auto& var = ac.obs_rms.var();
  files.emplace_back("obs_mean.npy",
                     npy("<f8", {mean.size()}, mean.data(), mean.size() * sizeof(double)));
  files.emplace_back("obs_var.npy",
                     npy("<f8", {var.size()}, var.data(), var.size() * sizeof(double)));
  files.emplace_back("obs_clip.npy", npy("<f4", {}, &ac.obs_clip, sizeof(float)));
  const uint8_t norm = ac.norm_obs ? 1 : 0;
  files.emplace_back("norm_obs.npy", npy("|b1", {}, &norm, 1));

  const std::string tmp = path + ".tmp";
  int err = 0;
  zip_t* za = zip_open(tmp.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (!za)
    throw RuntimeFailure("cannot write " + tmp + " (libzip error " + std::to_string(err) + ")");
  for (const auto& [name, bytes] : files) {
    zip_source_t* src = zip_source_buffer(za, bytes.data(), bytes.size(), 0);
    const zip_int64_t i = src ? zip_file_add(za, name.c_str(), src, ZIP_FL_OVERWRITE) : -1;
    if (i < 0) {
      if (src) zip_source_free(src);
      const std::string why = zip_strerror(za);
      zip_discard(za);
      throw RuntimeFailure("cannot write " + tmp + ": " + why);
    }
    zip_set_file_compression(za, static_cast<zip_uint64_t>(i), ZIP_CM_STORE, 0);
  }
  if (zip_close(za) != 0) {
    const std::string why = zip_strerror(za);
    zip_discard(za);
    throw RuntimeFailure("cannot write " + tmp + ": " + why);
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd < 0 || ::fsync(fd) != 0) {
    if (fd >= 0) ::close(fd);
    throw RuntimeFailure("cannot sync " + tmp);
  }
  ::close(fd);
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw RuntimeFailure("cannot rename " + tmp + ": " + ec.message());
}

}  // namespace ige::run
