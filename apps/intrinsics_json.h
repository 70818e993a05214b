#pragma once
/// @file
/// PinholeIntrinsics from the JSON object the commands write ("fx", "fy", "cx", "cy", "width",
/// "height"). Header-only, so that the benchmark peers, which are separate executables, read the
/// same form without linking the CLI library.

#include <nlohmann/json.hpp>

#include "datasets/types.h"

namespace vantage::apps {

/// The camera of j: fx, fy, cx, cy in pixels, width and height in pixels. Not validated.
/// @throws nlohmann::json::exception if a field is missing or not a number.
inline PinholeIntrinsics IntrinsicsFromJson(const nlohmann::json& j) {
    PinholeIntrinsics K;
    K.fx = j.at("fx").get<float>();
    K.fy = j.at("fy").get<float>();
    K.cx = j.at("cx").get<float>();
    K.cy = j.at("cy").get<float>();
    K.width = j.at("width").get<int>();
    K.height = j.at("height").get<int>();
    return K;
}

}  // namespace vantage::apps
