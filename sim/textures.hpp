// Target textures: built-in generators (deterministic for a seed) and PNG files.
// Texture pixel (c, r) covers the target point x = ((c + 0.5)/W - 0.5) width,
// y = ((r + 0.5)/H - 0.5) height: columns along +x, rows along +y of the target frame.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "scene.hpp"

namespace phomo::sim {

// 8-bit gray texture for the target (the file, or the generator's output). The natural
// textures (gravel, grass, brick: CC0; astronaut: public domain; from scikit-image)
// live in asset_dir().
std::string asset_dir();
bool is_natural_texture(const std::string& name);
cv::Mat target_texture(const TargetSpec& spec);

// "marks": white discs on black at these target coordinates (metres), radius in metres.
std::vector<cv::Point2d> mark_positions(const TargetSpec& spec);
double mark_radius(const TargetSpec& spec);

}  // namespace phomo::sim
