// `shelly run --html FILE`: the run's replay page (run_replay.h), with the CLI's errors.
#include "cli_common.h"
#include "run_replay.h"

namespace shelly::cli {

viewer::HtmlReport WriteRunHtml(const std::string& path, const executor::TaskSpec& spec,
                                const executor::RunRecord& record, const std::string& model_urdf) {
  const ik::RobotModel model = ik::RobotModel::FromUrdfFile(model_urdf);
  const ik::RobotModel world = WorldRobotOf(spec, model_urdf);
  viewer::HtmlReport report;
  try {
    const viewer::RunReplay replay = RunReplayOf(spec, record, model, world);
    // OctoMap prints its progress on the console: the exception says what went wrong.
    RunQuietly([&] { report = viewer::WriteRunReplayHtml(path, model, world, replay); });
  } catch (const viewer::ViewerError& e) {
    throw InputError(std::string("--html: ") + e.what());
  }
  return report;
}

}  // namespace shelly::cli
