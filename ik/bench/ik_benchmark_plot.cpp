// The IK benchmark's picture: success rate as a function of the time budget.
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "ik_benchmark.h"

namespace shelly::ik::bench {

void PlotIkBenchmark(const IkBenchReport& report, double budget_s, const std::string& png_path) {
  const int panel_w = 560, panel_h = 400, margin_l = 70, margin_b = 50, margin_t = 40,
            margin_r = 20;
  const int panels = static_cast<int>(report.protocols.size());
  cv::Mat img(panel_h, panel_w * panels, CV_8UC3, cv::Scalar(255, 255, 255));
  const double t_min_ms = 1e-3, t_max_ms = budget_s * 1e3;
  const cv::Scalar colours[] = {cv::Scalar(40, 40, 220), cv::Scalar(200, 120, 30),
                                cv::Scalar(40, 160, 40)};
  const auto font = cv::FONT_HERSHEY_SIMPLEX;
  for (int p = 0; p < panels; ++p) {
    const int x0 = p * panel_w + margin_l, x1 = (p + 1) * panel_w - margin_r;
    const int y0 = panel_h - margin_b, y1 = margin_t;
    auto X = [&](double ms) {
      const double f = std::log10(ms / t_min_ms) / std::log10(t_max_ms / t_min_ms);
      return x0 + static_cast<int>(std::lround(std::clamp(f, 0.0, 1.0) * (x1 - x0)));
    };
    auto Y = [&](double frac) { return y0 - static_cast<int>(std::lround(frac * (y0 - y1))); };
    // Grid and axes.
    for (double ms = t_min_ms; ms <= t_max_ms * 1.0001; ms *= 10) {
      cv::line(img, {X(ms), y0}, {X(ms), y1}, cv::Scalar(225, 225, 225), 1);
      char label[32];
      std::snprintf(label, sizeof label, ms < 0.01 ? "%.3f" : ms < 1 ? "%.2f" : "%.0f", ms);
      cv::putText(img, label, {X(ms) - 18, y0 + 18}, font, 0.4, cv::Scalar(60, 60, 60), 1,
                  cv::LINE_AA);
    }
    for (int k = 0; k <= 10; k += 2) {
      cv::line(img, {x0, Y(k / 10.0)}, {x1, Y(k / 10.0)}, cv::Scalar(225, 225, 225), 1);
      cv::putText(img, std::to_string(k * 10) + "%", {x0 - 45, Y(k / 10.0) + 4}, font, 0.4,
                  cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    }
    cv::rectangle(img, {x0, y1}, {x1, y0}, cv::Scalar(0, 0, 0), 1);
    cv::putText(img, "time budget per solve, ms (log)", {x0 + 120, panel_h - 12}, font, 0.45,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, "solved: " + report.protocols[p].protocol, {x0, y1 - 14}, font, 0.55,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    const auto& solvers = report.protocols[p].solvers;
    for (size_t s = 0; s < solvers.size(); ++s) {
      const auto& st = solvers[s];
      const cv::Scalar c = colours[s % 3];
      cv::Point prev(X(t_min_ms), Y(0.0));
      for (size_t i = 0; i < st.success_times_ms.size(); ++i) {
        const cv::Point pt(X(std::max(t_min_ms, st.success_times_ms[i])),
                           Y(static_cast<double>(i + 1) / st.samples));
        cv::line(img, prev, {pt.x, prev.y}, c, 2, cv::LINE_AA);
        cv::line(img, {pt.x, prev.y}, pt, c, 2, cv::LINE_AA);
        prev = pt;
      }
      cv::line(img, prev, {x1, prev.y}, c, 2, cv::LINE_AA);
      char legend[96];
      std::snprintf(legend, sizeof legend, "%s  %.2f%%  mean %.3f ms", st.name.c_str(),
                    100.0 * st.success_rate, st.mean_ms);
      cv::putText(img, legend, {x0 + 10, y1 + 20 + 18 * static_cast<int>(s)}, font, 0.45, c, 1,
                  cv::LINE_AA);
    }
  }
  if (!cv::imwrite(png_path, img)) throw std::runtime_error("cannot write PNG '" + png_path + "'");
}

}  // namespace shelly::ik::bench
