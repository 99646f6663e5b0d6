#include "shelly/perception/fiducials.h"

#include "apriltag_image.h"

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagStandard41h12.h>
}

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <string>

namespace shelly::perception {
namespace {

struct Family {
  apriltag_family_t* family;
  std::function<void(apriltag_family_t*)> destroy;
};

Family MakeFamily(const std::string& name) {
  if (name == "tag36h11") return {tag36h11_create(), tag36h11_destroy};
  if (name == "tag25h9") return {tag25h9_create(), tag25h9_destroy};
  if (name == "tag16h5") return {tag16h5_create(), tag16h5_destroy};
  if (name == "tagStandard41h12") return {tagStandard41h12_create(), tagStandard41h12_destroy};
  throw PerceptionError("tag family '" + name +
                        "' is not one of tag36h11, tag25h9, tag16h5, tagStandard41h12");
}

// Both poses of the planar ambiguity (IPPE, Collins & Bartoli 2014), the better one, then
// Levenberg-Marquardt on the corners. False if OpenCV finds none.
bool SolveSquarePose(const std::vector<cv::Point3d>& object,
                     const std::vector<cv::Point2d>& image_points, const Intrinsics& K,
                     cv::Mat* rvec, cv::Mat* tvec) {
  std::vector<cv::Mat> rvecs, tvecs;
  std::vector<double> errors;
  cv::solvePnPGeneric(object, image_points, K.K(), K.Distortion(), rvecs, tvecs, false,
                      cv::SOLVEPNP_IPPE_SQUARE, cv::noArray(), cv::noArray(), errors);
  if (rvecs.empty()) return false;
  size_t best = 0;
  for (size_t k = 1; k < rvecs.size(); ++k) {
    if (errors[k] < errors[best]) best = k;
  }
  *rvec = rvecs[best];
  *tvec = tvecs[best];
  cv::solvePnPRefineLM(object, image_points, K.K(), K.Distortion(), *rvec, *tvec);
  return true;
}

// The tag's printed pattern (black square plus half a cell of white margin), 10 px a cell.
cv::Mat TagTemplate(apriltag_family_t* family, int id, int px_per_cell) {
  const cv::Mat square = internal::TagSquareImage(family, id);
  cv::Mat big, t;
  cv::resize(square, big, cv::Size(), px_per_cell, px_per_cell, cv::INTER_NEAREST);
  big.convertTo(big, CV_32F, 1.0 / 255.0);
  const int margin = px_per_cell / 2;
  cv::copyMakeBorder(big, t, margin, margin, margin, margin, cv::BORDER_CONSTANT, cv::Scalar(1.0));
  return t;
}

// Refines the four corners by aligning the printed pattern to the image (ECC, Evangelidis &
// Psarakis 2008, homography model) from the corner-based pose: every edge pixel of the code
// contributes, not only the four corners. Returns why it failed (corners unchanged), or "".
std::string RefineCornersPhotometric(const cv::Mat& gray, apriltag_family_t* family, int id,
                                     const Intrinsics& K, double s, const cv::Mat& rvec,
                                     const cv::Mat& tvec, double max_shift_px,
                                     std::vector<cv::Point2d>* corners) {
  const int ppc = 10;
  const cv::Mat templ = TagTemplate(family, id, ppc);
  const int cells = family->width_at_border;
  const double cell = s / cells;
  const double half = 0.5 * (cells + 1) * cell;  // template covers T in [-half, half]^2
  const double mpp = cell / ppc;                 // metres a template pixel
  // Template pixel (i, j) -> T (x, y) = ((i + 0.5) mpp - half, (j + 0.5) mpp - half).
  const cv::Matx33d A(mpp, 0, 0.5 * mpp - half, 0, mpp, 0.5 * mpp - half, 0, 0, 1);
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  const cv::Matx33d Rt(R(0, 0), R(0, 1), tvec.at<double>(0), R(1, 0), R(1, 1), tvec.at<double>(1),
                       R(2, 0), R(2, 1), tvec.at<double>(2));
  cv::Matx33d W = K.K() * Rt * A;
  W = W * (1.0 / W(2, 2));
  cv::Mat warp(W);
  warp.convertTo(warp, CV_32F);
  cv::Mat image;
  gray.convertTo(image, CV_32F, 1.0 / 255.0);
  try {
    cv::findTransformECC(
        templ, image, warp, cv::MOTION_HOMOGRAPHY,
        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-7), cv::noArray(),
        3);
  } catch (const cv::Exception& e) {
    return std::string("ECC alignment failed: ") + e.what();
  }
  warp.convertTo(warp, CV_64F);
  // The black square's corners in T, in libapriltag's order, as template pixels.
  std::vector<cv::Point2d> refined(4);
  const double c = 0.5 * s;
  const double T_corners[4][2] = {{-c, c}, {c, c}, {c, -c}, {-c, -c}};
  for (int k = 0; k < 4; ++k) {
    const double i = (T_corners[k][0] + half) / mpp - 0.5, j = (T_corners[k][1] + half) / mpp - 0.5;
    const cv::Vec3d p = cv::Matx33d(warp) * cv::Vec3d(i, j, 1.0);
    refined[k] = cv::Point2d(p[0] / p[2], p[1] / p[2]);
    const double shift = cv::norm(refined[k] - (*corners)[k]);
    if (!(shift <= max_shift_px)) {  // also NaN
      return "ECC moved corner " + std::to_string(k) + " by " + std::to_string(shift) +
             " px (more than max_refinement_shift_px = " + std::to_string(max_shift_px) + ")";
    }
  }
  *corners = refined;
  return "";
}

}  // namespace

std::vector<TagDetection> DetectTags(const cv::Mat& image, const Intrinsics& K,
                                     const TagDetectorOptions& options) {
  K.Validate();
  if (!(options.tag_size_m > 0) || !std::isfinite(options.tag_size_m)) {
    throw PerceptionError("tag detector: field 'tag_size_m' must be finite and > 0");
  }
  if (!(options.quad_decimate > 0) || !std::isfinite(options.quad_decimate))
    throw PerceptionError("tag detector: field 'quad_decimate' must be finite and > 0");
  if (!(options.max_refinement_shift_px >= 0))
    throw PerceptionError("tag detector: field 'max_refinement_shift_px' must be >= 0");
  if (image.empty()) throw PerceptionError("tag detector: the image is empty");
  if (image.type() != CV_8UC1 && image.type() != CV_8UC3 && image.type() != CV_8UC4) {
    throw PerceptionError("tag detector: the image is " + cv::typeToString(image.type()) +
                          "; it must be 8-bit grey (CV_8UC1), BGR (CV_8UC3) or BGRA (CV_8UC4)");
  }
  if (image.cols != K.width || image.rows != K.height) {
    throw PerceptionError("tag detector: image is " + std::to_string(image.cols) + "x" +
                          std::to_string(image.rows) + ", the intrinsics say " +
                          std::to_string(K.width) + "x" + std::to_string(K.height));
  }
  Family fam = MakeFamily(options.family);
  std::unique_ptr<apriltag_family_t, std::function<void(apriltag_family_t*)>> family_guard(
      fam.family, fam.destroy);
  // libapriltag decimates to 1 + (n - 1) / floor(d) pixels (2/3 n for d = 1.5) and reads out of
  // bounds below 3: every size up to 2 d crashes it (measured for d = 1, 1.5, 2, 3, 8).
  const int min_side = 3 * std::max(1, static_cast<int>(std::ceil(options.quad_decimate)));
  if (std::min(image.cols, image.rows) < min_side) return {};
  cv::Mat gray;
  if (image.type() == CV_8UC3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else if (image.type() == CV_8UC4) {
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  } else {
    gray = image;
  }
  if (!gray.isContinuous()) gray = gray.clone();

  std::unique_ptr<apriltag_detector_t, void (*)(apriltag_detector_t*)> detector(
      apriltag_detector_create(), apriltag_detector_destroy);
  apriltag_detector_add_family(detector.get(), fam.family);
  detector->quad_decimate = options.quad_decimate;
  detector->nthreads = std::max(1, options.threads);
  detector->refine_edges = true;
  image_u8_t im{gray.cols, gray.rows, static_cast<int32_t>(gray.step), gray.data};
  zarray_t* found = apriltag_detector_detect(detector.get(), &im);

  std::vector<TagDetection> out;
  const double s = options.tag_size_m;
  // libapriltag's corners p[0..3] are its ideal corners (-1, 1), (1, 1), (1, -1), (-1, -1),
  // whose y axis points up the printed tag: in T (y down) they are these, which is also the
  // order SOLVEPNP_IPPE_SQUARE asks for.
  const std::vector<cv::Point3d> object = {
      {-s / 2, s / 2, 0}, {s / 2, s / 2, 0}, {s / 2, -s / 2, 0}, {-s / 2, -s / 2, 0}};
  for (int i = 0; i < zarray_size(found); ++i) {
    apriltag_detection_t* det = nullptr;
    zarray_get(found, i, &det);
    TagDetection d;
    d.family = options.family;
    d.id = det->id;
    d.hamming = det->hamming;
    d.decision_margin = det->decision_margin;
    // libapriltag puts pixel centres at +0.5 (its origin is the image's top-left corner);
    // OpenCV and Intrinsics put them at integers.
    std::vector<cv::Point2d> image_points;
    for (int k = 0; k < 4; ++k) image_points.emplace_back(det->p[k][0] - 0.5, det->p[k][1] - 0.5);
    cv::Mat rvec, tvec;
    if (!SolveSquarePose(object, image_points, K, &rvec, &tvec)) continue;
    if (options.refine_photometric && K.HasDistortion()) {
      d.refinement = TagDetection::Refinement::kSkippedDistortion;
    } else if (options.refine_photometric) {
      std::vector<cv::Point2d> refined = image_points;
      d.refinement_error = RefineCornersPhotometric(gray, fam.family, det->id, K, s, rvec, tvec,
                                                    options.max_refinement_shift_px, &refined);
      cv::Mat rvec_refined = rvec.clone(), tvec_refined = tvec.clone();
      if (d.refinement_error.empty() &&
          !SolveSquarePose(object, refined, K, &rvec_refined, &tvec_refined)) {
        d.refinement_error = "no pose fits the refined corners";
      }
      if (d.refinement_error.empty()) {
        d.refinement = TagDetection::Refinement::kRefined;
        image_points = refined;
        rvec = rvec_refined;
        tvec = tvec_refined;
      } else {
        d.refinement = TagDetection::Refinement::kFailed;  // libapriltag's corners and pose
      }
    }
    cv::Matx33d R;
    cv::Rodrigues(rvec, R);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) d.X_CT.linear()(r, c) = R(r, c);
      d.X_CT.translation()[r] = tvec.at<double>(r);
    }
    std::vector<cv::Point2d> reprojected;
    cv::projectPoints(object, rvec, tvec, K.K(), K.Distortion(), reprojected);
    double sum = 0;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d e = reprojected[k] - image_points[k];
      sum += e.dot(e);
    }
    d.reprojection_error_px = std::sqrt(sum / 4);
    // Corners in T's order: top-left, top-right, bottom-right, bottom-left = p[3], p[2], p[1],
    // p[0].
    for (int k = 0; k < 4; ++k)
      d.corners_px[k] = Eigen::Vector2d(image_points[3 - k].x, image_points[3 - k].y);
    out.push_back(d);
  }
  apriltag_detections_destroy(found);
  return out;
}

Eigen::Isometry3d HandPoseFromTag(const ik::RobotModel& model, const Eigen::Isometry3d& X_WC,
                                  const Eigen::Isometry3d& X_CT, const std::string& tag_link,
                                  const std::string& hand_link) {
  const int tag = model.link_index(tag_link), hand = model.link_index(hand_link);
  std::vector<Eigen::Isometry3d> X_home, X_mid;
  model.ForwardKinematicsAllLinks(model.home_configuration(), &X_home);
  model.ForwardKinematicsAllLinks(0.5 * (model.lower_limits() + model.upper_limits()), &X_mid);
  const Eigen::Isometry3d X_TH = X_home[tag].inverse() * X_home[hand];
  if (!X_TH.isApprox(X_mid[tag].inverse() * X_mid[hand], 1e-9)) {
    throw PerceptionError("HandPoseFromTag: links '" + tag_link + "' and '" + hand_link +
                          "' are not rigidly connected");
  }
  return X_WC * X_CT * X_TH;
}

}  // namespace shelly::perception
