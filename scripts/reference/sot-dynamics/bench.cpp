// Pinocchio C++ timings of the algorithms sot-dynamics benchmarks, on the same URDF.
// Build and run with run_bench.sh (links the libraries of the `pin` wheel). The model comes
// from hrp2_model.hpp, generated from the URDF by export_cpp_model.py.
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include "hrp2_model.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <vector>

using namespace pinocchio;

static double median_ns(const std::function<void()>& f) {
  const int batch = 2000, batches = 31;
  std::vector<double> t;
  for (int i = 0; i < 200; ++i) f();
  for (int b = 0; b < batches; ++b) {
    auto s = std::chrono::steady_clock::now();
    for (int i = 0; i < batch; ++i) f();
    auto e = std::chrono::steady_clock::now();
    t.push_back(std::chrono::duration<double, std::nano>(e - s).count() / batch);
  }
  std::sort(t.begin(), t.end());
  return t[batches / 2];
}

int main(int argc, char** argv) {
  (void)argc;
  (void)argv;
  Model model = make_hrp2();
  model.armature.setConstant(0.2);
  model.armature.head<6>().setZero();
  Data data(model);
  Eigen::VectorXd lo = model.lowerPositionLimit, hi = model.upperPositionLimit;
  lo.head<3>().setConstant(-1);
  hi.head<3>().setConstant(1);
  Eigen::VectorXd q = randomConfiguration(model, lo, hi);
  Eigen::VectorXd v = Eigen::VectorXd::Random(model.nv), a = Eigen::VectorXd::Random(model.nv);
  Data::Matrix6x J(6, model.nv);
  FrameIndex sole = model.getFrameId("r_sole");
  std::printf("{\"nv\": %d", (int)model.nv);
  auto rep = [](const char* n, double ns) { std::printf(", \"%s\": %.1f", n, ns); };
  rep("forward_kinematics_q_v_a", median_ns([&] { forwardKinematics(model, data, q, v, a); }));
  rep("forward_kinematics_q", median_ns([&] { forwardKinematics(model, data, q); }));
  rep("rnea", median_ns([&] { rnea(model, data, q, v, a); }));
  rep("crba", median_ns([&] { crba(model, data, q, Convention::WORLD); }));
  rep("aba", median_ns([&] { aba(model, data, q, v, a, Convention::LOCAL); }));
  rep("compute_joint_jacobians", median_ns([&] { computeJointJacobians(model, data, q); }));
  computeJointJacobians(model, data, q);
  updateFramePlacements(model, data);
  rep("frame_jacobian_lwa_x89", median_ns([&] {
        for (int k = 0; k < 89; ++k) {
          J.setZero();
          getFrameJacobian(model, data, sole, LOCAL_WORLD_ALIGNED, J);
        }
      }));
  rep("frame_jacobian_lwa", median_ns([&] { J.setZero(); getFrameJacobian(model, data, sole, LOCAL_WORLD_ALIGNED, J); }));
  rep("com_jacobian", median_ns([&] { jacobianCenterOfMass(model, data, q); }));
  crba(model, data, q, Convention::WORLD);
  data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
  rep("cholesky_decompose", median_ns([&] { cholesky::decompose(model, data); }));
  rep("compute_all_terms", median_ns([&] { computeAllTerms(model, data, q, v); }));
  std::printf("}\n");
  return 0;
}
