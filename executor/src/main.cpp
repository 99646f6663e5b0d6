// `shelly`: the command line of the Shelly manipulation stack. Options are CLI11's, one
// file per command family (cmd_*.cpp) over cli_common.h.
#include <csignal>
#include <cstdio>
#include <iostream>
#include <set>
#include <string>

#include "cli_common.h"
#include "commands.h"

namespace {

using namespace shelly::cli;

const char* kMainHelp =
    "shelly - motion stack for the Shelly social robot\n"
    "\n"
    "usage: shelly <command> [options]      'shelly <command> --help' for its options\n"
    "\n"
    "commands:\n"
    "  ik          solve one IK target for a chain and print the joint values and errors\n"
    "  fk          print the tip pose of a chain at a configuration\n"
    "  check       is a configuration of a chain in collision? distance to the nearest body\n"
    "  acm         generate the allowed collision matrix by sampling (to --out FILE, or stdout)\n"
    "  tag IMAGE   every AprilTag in an image with its id, corners and pose\n"
    "  simulate DIR  write simulated RGB-D frames of the tabletop (the layout 'map' reads)\n"
    "  map DIR     OctoMap (.bt) from a folder of RGB-D frames; prints the table and cup\n"
    "  world       write the simulated Shelly's world robot (a seeded perturbation of the URDF)\n"
    "  bench ik    the TRAC-IK protocol against KDL's LMA and NR_JL solvers\n"
    "  bench collision  median time of a full right-arm state check (self, scene, OctoMap)\n"
    "  bench perception self-filter + OctoMap time, leak rate, cup and tag errors\n"
    "  view        a self-contained HTML page of the robot, its world and replays\n"
    "  plan        a collision-free right-arm path to a goal (path CSV, PNG)\n"
    "  bench planning   the planning problem set against OMPL as most users set it up\n"
    "  study grasp side grasps of a mug handle over issue 10's grid; the hand tag's visibility\n"
    "  help        this text\n"
    "\n"
    "robot files: --urdf PATH, else $SHELLY_URDF, else the robot shipped with the binary\n"
    "(<prefix>/share/shelly/shelly.urdf when installed, meshes/shelly/shelly.urdf of the\n"
    "source tree when run as build/executor/shelly).\n"
    "\n"
    "units: metres, radians, seconds (unless a flag says ms or px). --json prints one JSON\n"
    "object (non-finite numbers as null).\n"
    "exit codes: 0 ok, 1 expected failure (no IK solution, benchmark goal missed, no cup or\n"
    "tag), 2 command-line usage (unknown option, malformed or out-of-range flag value),\n"
    "3 bad input data (URDF, ACM, images, .joints files, unwritable output, a value the\n"
    "robot model rejects), 4 internal error.\n";

int Run(int argc, char** argv) {
  CLI::App app{"shelly - motion stack for the Shelly social robot", "shelly"};
  app.require_subcommand(1);
  Commands commands;
  AddIkCommands(&app, &commands);
  AddCollisionCommands(&app, &commands);
  AddPerceptionCommands(&app, &commands);
  AddBenchCommands(&app, &commands);
  AddViewCommands(&app, &commands);
  AddExecutorCommands(&app, &commands);
  AddPlanningCommands(&app, &commands);
  AddStudyCommands(&app, &commands);

  if (argc < 2) {
    std::cerr << kMainHelp;
    return kExitUsage;
  }
  const std::string cmd = argv[1];
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    std::cout << kMainHelp;
    return kExitOk;
  }
  // Name an unknown command or benchmark as such (CLI11 would call it an extra argument).
  std::set<std::string> names;
  for (const CLI::App* sub : app.get_subcommands({})) names.insert(sub->get_name());
  if (names.count(cmd) == 0) throw UsageError("unknown command '" + cmd + "'");
  if (cmd == "bench" && argc >= 3 && argv[2][0] != '-') {
    const std::string what = argv[2];
    if (what != "ik" && what != "collision" && what != "perception" && what != "planning") {
      throw UsageError("unknown benchmark '" + what +
                       "' (available: ik, collision, perception, planning)");
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help: the chosen command's help
    std::string where = cmd;
    if (cmd == "bench" && argc >= 3 && argv[2][0] != '-') where += std::string(" ") + argv[2];
    std::cerr << "shelly " << where << ": " << e.what() << "\n(see 'shelly " << where
              << " --help')\n";
    return kExitUsage;
  }
  for (const Command& c : commands) {
    if (c.app->parsed()) return c.run();
  }
  throw UsageError("no command given");
}

}  // namespace

int main(int argc, char** argv) {
  try {
    SilenceLibraries();
    // A write beyond the file-size limit fails (and is reported) instead of killing us.
    std::signal(SIGXFSZ, SIG_IGN);
    return Run(argc, argv);
  } catch (const std::exception& e) {
    return ReportException(e);
  } catch (...) {
    std::fputs("shelly: internal error: an unknown exception\n", stderr);
    return kExitInternal;
  }
}
