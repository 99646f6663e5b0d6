// Test helper: paths that exist but are not regular files — a folder, /dev/zero (reads
// forever), a FIFO (opening it blocks) and a symlink to /dev/zero — for the tests that every
// file reader refuses them naming the path.
#pragma once

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace shelly::test {

/// Creates "<TempDir>/<stem>_dir", "<stem>_fifo" and "<stem>_zero_link<link_suffix>" and
/// returns them with /dev/zero. @throws std::runtime_error if the FIFO cannot be made.
inline std::vector<std::string> NotRegularFiles(const std::string& stem,
                                                const std::string& link_suffix = "") {
  const std::string base = ::testing::TempDir() + "/" + stem;
  const std::string dir = base + "_dir", fifo = base + "_fifo",
                    link = base + "_zero_link" + link_suffix;
  std::filesystem::create_directories(dir);
  std::filesystem::remove(fifo);
  if (mkfifo(fifo.c_str(), 0600) != 0) throw std::runtime_error("cannot make FIFO " + fifo);
  std::filesystem::remove(link);
  std::filesystem::create_symlink("/dev/zero", link);
  return {dir, "/dev/zero", fifo, link};
}

}  // namespace shelly::test
