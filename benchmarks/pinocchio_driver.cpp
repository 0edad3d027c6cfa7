// The computed-torque torque by Pinocchio's C++ (double), per call, for
// benchmarks/bench_codegen.py: tau = rnea(q, v, ddq_d + kv (dq_d - v) + kp (q_d - q)).
//
// Usage: pinocchio_driver model.bin [calls]   (model.bin from pinocchio.Model.saveToBinary)
// Prints the best of 7 timings in nanoseconds per call. Built with -O3, never
// -march=native (it crashes code sharing inline functions with libpinocchio).
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s model.bin [calls]\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  model.loadFromBinary(argv[1]);
  pinocchio::Data data(model);
  const long calls = argc > 2 ? std::atol(argv[2]) : 200000;
  const int states = 64;
  const Eigen::Index n = model.nv;
  std::vector<Eigen::VectorXd> q, v, qd, dqd, ddqd;
  std::srand(12345);
  for (int k = 0; k < states; ++k) {
    q.push_back(Eigen::VectorXd::Random(n) * 2.0);
    v.push_back(Eigen::VectorXd::Random(n) * 2.0);
    qd.push_back(Eigen::VectorXd::Random(n) * 2.0);
    dqd.push_back(Eigen::VectorXd::Random(n) * 2.0);
    ddqd.push_back(Eigen::VectorXd::Random(n) * 2.0);
  }
  const Eigen::VectorXd kp = Eigen::VectorXd::Constant(n, 100.0);
  const Eigen::VectorXd kv = Eigen::VectorXd::Constant(n, 20.0);
  Eigen::VectorXd u(n);
  volatile double sink = 0.0;
  double best = 1e30;
  for (int r = 0; r < 7; ++r) {
    const auto start = std::chrono::steady_clock::now();
    for (long k = 0; k < calls; ++k) {
      const int s = static_cast<int>(k % states);
      u = ddqd[s] + kv.cwiseProduct(dqd[s] - v[s]) + kp.cwiseProduct(qd[s] - q[s]);
      sink = sink + pinocchio::rnea(model, data, q[s], v[s], u)[0];
    }
    const double ns =
        std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - start)
            .count() / static_cast<double>(calls);
    if (ns < best) best = ns;
  }
  std::printf("%.2f\n", best);
  return 0;
}
