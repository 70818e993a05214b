#pragma once
/// @file
/// `--size WxH`: inputs are centre-cropped to the target's aspect ratio and resampled to it,
/// and the intrinsics follow (pixel-centre convention), so that every stage can run at the
/// thesis's 320x180 on any sensor.

#include "datasets/types.h"

namespace vantage {

/// An integer centre crop of a source image followed by a resize to width x height.
struct CropResize {
    int x0 = 0, y0 = 0;          // top-left of the crop in the source, pixels
    int crop_w = 0, crop_h = 0;  // crop size in the source, pixels
    int width = 0, height = 0;   // output size, pixels

    /// The crop of a src_w x src_h image to the aspect of width x height (rounded to whole
    /// pixels, centred). @throws vantage::InvalidArgument on non-positive sizes.
    static CropResize To(int src_w, int src_h, int width, int height);
    /// True when it changes nothing.
    bool IsIdentity() const { return x0 == 0 && y0 == 0 && crop_w == width && crop_h == height; }

    /// The camera of the output image, given the source image's camera.
    PinholeIntrinsics Apply(const PinholeIntrinsics& K) const;
    /// Colour: area averaging when shrinking, bilinear when enlarging.
    ColorImage Apply(const ColorImage& image) const;
    /// Depth: nearest neighbour (no mixed depths across edges; 0 stays invalid).
    DepthImage Apply(const DepthImage& depth) const;
};

}  // namespace vantage
