// Test helper: the same URDF read by KDL (an independent implementation) for cross-checks.
#pragma once

#include <Eigen/Geometry>
#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <stdexcept>
#include <string>

namespace shelly::test {

inline KDL::Chain KdlChain(const std::string& urdf, const std::string& root,
                           const std::string& tip) {
  KDL::Tree tree;
  if (!kdl_parser::treeFromFile(urdf, tree))
    throw std::runtime_error("kdl_parser failed on " + urdf);
  KDL::Chain chain;
  if (!tree.getChain(root, tip, chain))
    throw std::runtime_error("no KDL chain " + root + " -> " + tip);
  return chain;
}

inline Eigen::Isometry3d ToEigen(const KDL::Frame& F) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = F.M(r, c);
    X.translation()[r] = F.p[r];
  }
  return X;
}

}  // namespace shelly::test
