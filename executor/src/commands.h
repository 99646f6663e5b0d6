// The command families of `shelly`; each adds its subcommands to the app.
#pragma once

#include "cli_common.h"

namespace shelly::cli {

void AddIkCommands(CLI::App* app, Commands* commands);          // ik, fk (cmd_ik.cpp)
void AddCollisionCommands(CLI::App* app, Commands* commands);   // check, acm (cmd_collision.cpp)
void AddPerceptionCommands(CLI::App* app, Commands* commands);  // tag, simulate, map
void AddBenchCommands(CLI::App* app, Commands* commands);       // bench ik|collision|perception
void AddViewCommands(CLI::App* app, Commands* commands);        // view (cmd_view.cpp)
void AddExecutorCommands(CLI::App* app, Commands* commands);    // world (cmd_executor.cpp)
/// plan, bench planning (cmd_planning.cpp); after AddBenchCommands (it adds to `bench`).
void AddPlanningCommands(CLI::App* app, Commands* commands);
void AddStudyCommands(CLI::App* app, Commands* commands);      // study grasp (cmd_study.cpp)

}  // namespace shelly::cli
