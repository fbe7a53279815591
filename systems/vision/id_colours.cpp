// The id image as colours for people (vision.hpp's colour_ids): the debug view of `ige render
// --vision-debug`.
#include <cmath>

#include "systems/vision/vision.hpp"

namespace ige::vision {

void colour_ids(std::span<const uint16_t> ids, std::vector<uint8_t>& rgba) {
  rgba.resize(ids.size() * 4);
  for (size_t i = 0; i < ids.size(); ++i) {
    uint8_t* p = &rgba[4 * i];
    p[3] = 255;
    if (ids[i] == VisionSystem::kNoObject) {
      p[0] = p[1] = p[2] = 0;
      continue;
    }
    float h = std::fmod(0.618034f * static_cast<float>(ids[i] + 1), 1.0f) * 6.0f;
    float x = 1.0f - std::abs(std::fmod(h, 2.0f) - 1.0f);
    float r = 0, g = 0, b = 0;
    switch (static_cast<int>(h)) {
      case 0:
        r = 1, g = x;
        break;
      case 1:
        r = x, g = 1;
        break;
      case 2:
        g = 1, b = x;
        break;
      case 3:
        g = x, b = 1;
        break;
      case 4:
        r = x, b = 1;
        break;
      default:
        r = 1, b = x;
        break;
    }
    p[0] = static_cast<uint8_t>(40 + 215 * r);
    p[1] = static_cast<uint8_t>(40 + 215 * g);
    p[2] = static_cast<uint8_t>(40 + 215 * b);
  }
}

}  // namespace ige::vision
