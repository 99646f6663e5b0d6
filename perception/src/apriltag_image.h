// Private to shelly_perception: the printed pattern of a libapriltag tag.
#pragma once

extern "C" {
#include <apriltag/apriltag.h>
}

#include <opencv2/core.hpp>

namespace shelly::perception::internal {

/// The black-bordered square of tag `id` (width_at_border cells, one pixel a cell; 0 black,
/// 255 white), without the white border apriltag_to_image adds.
inline cv::Mat TagSquareImage(apriltag_family_t* family, int id) {
  image_u8_t* im = apriltag_to_image(family, id);
  const int border = (family->total_width - family->width_at_border) / 2;
  cv::Mat out(family->width_at_border, family->width_at_border, CV_8UC1);
  for (int y = 0; y < out.rows; ++y) {
    for (int x = 0; x < out.cols; ++x) {
      out.at<unsigned char>(y, x) = im->buf[(y + border) * im->stride + x + border];
    }
  }
  image_u8_destroy(im);
  return out;
}

}  // namespace shelly::perception::internal
