// Pinocchio's ABA timed in C++ (no Python binding): the peer the compiled flexspace kernels are held to.
// Input (text, written by benchmarks/native.py from the Python-built Pinocchio model, so both time the
// same model): the gravity (3), njoints-1 lines "parent kind ax ay az R(9, row-major) p(3) mass lever(3) I(9)" (kind 0 free
// flyer, 1 revolute about the unaligned axis), then q, v, tau. Prints "us <best of 5 per call>" and
// "ddq <values>" (checked against pinocchio.aba from Python by native.py).
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>

namespace pin = pinocchio;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: aba MODEL_AND_STATE.txt N\n");
    return 2;
  }
  std::ifstream in(argv[1]);
  long n = std::atol(argv[2]);
  int nj;
  in >> nj;
  pin::Model model;
  Eigen::Vector3d g;
  in >> g[0] >> g[1] >> g[2];
  model.gravity = pin::Motion(g, Eigen::Vector3d::Zero());
  for (int j = 1; j <= nj; ++j) {
    int parent, kind;
    Eigen::Vector3d axis, p, lever;
    Eigen::Matrix3d R, I;
    double mass;
    in >> parent >> kind >> axis[0] >> axis[1] >> axis[2];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) in >> R(r, c);
    in >> p[0] >> p[1] >> p[2] >> mass >> lever[0] >> lever[1] >> lever[2];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) in >> I(r, c);
    pin::SE3 placement(R, p);
    pin::JointIndex id;
    std::string name = "j" + std::to_string(j);
    if (kind == 0)
      id = model.addJoint(parent, pin::JointModelFreeFlyer(), placement, name);
    else
      id = model.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), placement, name);
    model.appendBodyToJoint(id, pin::Inertia(mass, lever, I), pin::SE3::Identity());
  }
  Eigen::VectorXd q(model.nq), v(model.nv), tau(model.nv);
  for (int k = 0; k < model.nq; ++k) in >> q[k];
  for (int k = 0; k < model.nv; ++k) in >> v[k];
  for (int k = 0; k < model.nv; ++k) in >> tau[k];
  if (!in) {
    std::fprintf(stderr, "%s: truncated model or state\n", argv[1]);
    return 2;
  }
  pin::Data data(model);
  pin::aba(model, data, q, v, tau);
  double best = 1e300;
  for (int rep = 0; rep < 5; ++rep) {
    auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < n; ++k) pin::aba(model, data, q, v, tau);
    auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double>(t1 - t0).count() / n);
  }
  std::printf("us %.6f\nddq", best * 1e6);
  for (int k = 0; k < model.nv; ++k) std::printf(" %.17g", data.ddq[k]);
  std::printf("\n");
  return 0;
}
