// The small layer under every `shelly` command: exit codes, error types, flag parsing with
// range checks, robot-file location, output-path checks, JSON helpers and the progress line.
// Nothing here knows a command; commands (cmd_*.cpp) know nothing of each other.
#pragma once

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "shelly/ik/kinematic_chain.h"
#include "shelly/ik/robot_model.h"

namespace shelly::cli {

// Exit codes of every command.
constexpr int kExitOk = 0;       ///< success
constexpr int kExitFailure = 1;  ///< an expected failure: no IK solution, goal missed, no cup
constexpr int kExitUsage = 2;  ///< the command line: unknown option, malformed or out-of-range flag
constexpr int kExitInput = 3;  ///< bad input data: file contents, unwritable output, values
                               ///< the robot model rejects (unknown link, outside joint limits)
constexpr int kExitInternal = 4;  ///< a bug or the machine (out of memory): not the user's input

/// A flag's value is malformed or outside the flag's stated range (exit 2). The message
/// names the flag.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Input data is bad: a file's contents (naming file:line), an unwritable output path, a
/// value the model rejects (exit 3). The libraries' ModelError, CollisionError and
/// PerceptionError also exit 3.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Maps an exception to an exit code and writes "shelly: MESSAGE" to stderr.
int ReportException(const std::exception& e);

/// One registered command: its CLI11 subcommand and what runs when it was chosen.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};
using Commands = std::vector<Command>;

// --- flag values (every parser names the flag in its UsageError) ---

/// Maximum |coordinate| of a position or direction component accepted on the command line, m.
constexpr double kMaxCoordinate = 1e3;

/// A finite decimal number (strtod syntax; "inf" and "nan" are rejected).
double ParseDouble(const std::string& text, const std::string& flag);
/// ParseDouble within [lo, hi]; `unit` is printed with the range.
double ParseInRange(const std::string& text, const std::string& flag, double lo, double hi,
                    const std::string& unit);
/// A duration in seconds within (0, max_s].
double ParseDuration(const std::string& text, const std::string& flag, double max_s);
/// A decimal integer (digits, optional '-') within [lo, hi]; no overflow, no octal or hex.
long long ParseInteger(const std::string& text, const std::string& flag, long long lo,
                       long long hi);
/// A random seed: decimal digits, 0 .. 2^64 - 1.
std::uint64_t ParseSeed(const std::string& text, const std::string& flag);
/// Three finite components, each |c| <= kMaxCoordinate (flag[i] named on error).
Eigen::Vector3d ParsePoint(const std::vector<std::string>& values, const std::string& flag);
/// ParsePoint, and not the zero vector (norm >= 1e-9).
Eigen::Vector3d ParseDirection(const std::vector<std::string>& values, const std::string& flag);

// --- chains and configurations ---

/// --chain right_arm|left_arm|head, or --root LINK --tip LINK.
struct ChainFlags {
  std::string chain;
  std::string root;
  std::string tip;
};
void AddChainFlags(CLI::App* app, ChainFlags* flags);
/// @throws UsageError for a bad combination or name, ModelError for an unknown link.
ik::KinematicChain MakeChain(const ik::RobotModel& model, const ChainFlags& flags);

/// "home", "mid" or "q1,..,qn" (radians, the chain's joint order). With `check_limits`,
/// a value outside a joint's limits is an InputError naming the joint, value and limits.
Eigen::VectorXd ParseConfiguration(const ik::KinematicChain& chain, const std::string& spec,
                                   const std::string& flag, bool check_limits);

// --- robot files ---

/// --urdf PATH (shared by every command that reads the robot).
void AddUrdfFlag(CLI::App* app, std::string* urdf);
/// A file shipped with the binary, found from the executable's own location:
/// <exe>/../share/shelly/<installed_name> (an install prefix) or <exe>/../../<source_path>
/// (the build tree build/executor/ in the source tree).
/// @throws InputError "no <what> found next to <exe> (tried ...); <instead>" if neither exists.
std::string FindShippedFile(const std::string& installed_name, const std::string& source_path,
                            const std::string& what, const std::string& instead);
/// The URDF to read: `flag_value` if not empty, else $SHELLY_URDF, else the shipped robot
/// found next to the executable: <exe>/../share/shelly/shelly.urdf (an install prefix) or
/// <exe>/../../meshes/shelly/shelly.urdf (the build tree build/executor/ in the source tree).
/// @throws InputError listing the places tried if none exists.
std::string ResolveUrdf(const std::string& flag_value);
/// The ACM next to a URDF: "x/shelly.urdf" -> "x/shelly.acm".
std::string AcmPathFor(const std::string& urdf);
/// Loads the URDF at `path` and checks that the simulated Shelly can drive it (its arm, finger
/// and head motors are revolute joints with a velocity limit, `backlash_rad` fits them, it has
/// the links the simulated world reads: the camera's optical frame, the hand's tags), before
/// any work. @throws ik::ModelError (unreadable or invalid URDF) or InputError (not a robot the
/// simulator can drive), each message starting with `where` ("t.task:2: world urdf: ",
/// "--world-urdf: ").
void CheckSimulatedRobot(const std::string& path, const std::map<std::string, double>& backlash_rad,
                         const std::string& where);
/// The end-frame reading of sigma (executor::SolveEndFrameSigma) on the URDF at `urdf_path`,
/// before any work: a pair no end-frame error of this robot can have is bad input.
/// @throws InputError starting with `where` ("t.task:10: sigma_at: ", "") and the solver's reason.
void CheckEndFrameSigma(const std::string& urdf_path, double sigma_t_m, double sigma_r_rad,
                        const std::string& where);

// --- output paths (checked before the work) ---

/// @throws InputError if `path` cannot be created or overwritten (its folder is missing or
/// not writable, or it is a folder), naming `flag`.
void CheckWritableFile(const std::string& path, const std::string& flag);
/// CheckWritableFile, and the name ends in .png, an existing file is a regular file and a new
/// one can be created (it is created and removed again). @throws UsageError (not .png) or
/// InputError naming the flag.
void CheckWritablePng(const std::string& path, const std::string& flag);
/// Writes `text` to `path`. @throws InputError naming the path if writing fails.
void WriteTextFile(const std::string& path, const std::string& text);

// --- output ---

/// A JSON number, or null when not finite (the status beside it says why).
nlohmann::json Number(double value);
nlohmann::json Array(const Eigen::VectorXd& v);
/// Prints `j` on one line (non-finite numbers are already null).
void PrintJson(const nlohmann::json& j);
/// "a, b, c" with `precision` decimals.
std::string Join(const Eigen::VectorXd& v, int precision = 6);
/// URDF roll-pitch-yaw (R = Rz(Y) Ry(P) Rx(R)) and back.
Eigen::Matrix3d RpyToMatrix(const Eigen::Vector3d& rpy);
Eigen::Vector3d MatrixToRpy(const Eigen::Matrix3d& R);

/// One progress line on stderr when it is a terminal ("  LABEL  done / total (pct %)"),
/// ended when done; nothing otherwise (logs stay clean).
void ShowProgress(const std::string& label, int done, int total);

/// Silences the libraries' own console output (urdfdom through console_bridge, OpenCV's
/// logger); their failures reach the user as our exceptions instead (urdfdom's error text is
/// kept and quoted by ReportException after a ModelError).
void SilenceLibraries();

/// Runs `f` with the process's stdout and stderr (file descriptors 1 and 2) sent to
/// /dev/null, for library calls that print unconditionally (OctoMap's " done.").
void RunQuietly(const std::function<void()>& f);

}  // namespace shelly::cli
