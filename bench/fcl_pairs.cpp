// FCL's distance for the cylinder pairs `odt-dev pairs-bench` wrote (its --poses file): per step,
// fcl::distance for every counted pair, as the shared peer calls it (Debian's libfcl-dev 0.7,
// DistanceRequest with distance_tolerance 1e-6 and the libccd GJK solver), timed over the pairs;
// and each cylinder's nearest partner of each kind, for the comparison with ODT's.
//
// Build: g++ -std=c++17 -O2 -DNDEBUG $(pkg-config --cflags eigen3) bench/fcl_pairs.cpp -o fcl_pairs -lfcl -lccd
// Run:   fcl_pairs POSES REPS > out.json

#include <fcl/fcl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

struct Pair {
  int i, j;
  int kind;  // 0 ROBOT, 1 SELF
};

struct Cylinder {
  double r, h;
  Eigen::Quaterniond q;
  Eigen::Vector3d t;
};

static void fail(const std::string& what) {
  std::cerr << "fcl_pairs: " << what << "\n";
  std::exit(1);
}

int main(int argc, char** argv) {
  if (argc != 3) fail("usage: fcl_pairs POSES REPS");
  std::ifstream in(argv[1]);
  if (!in) fail(std::string("cannot read ") + argv[1]);
  const int reps = std::max(1, std::atoi(argv[2]));
  std::string word;
  size_t n_pairs = 0, n_steps = 0;
  in >> word >> n_pairs;
  if (word != "pairs") fail("expected 'pairs N'");
  std::vector<Pair> pairs(n_pairs);
  for (auto& p : pairs) {
    std::string kind;
    in >> word >> p.i >> p.j >> kind;
    if (word != "p") fail("expected 'p I J KIND'");
    p.kind = kind == "ROBOT" ? 0 : 1;
  }
  in >> word >> n_steps;
  if (word != "steps") fail("expected 'steps N'");
  std::vector<std::vector<Cylinder>> steps(n_steps);
  for (auto& step : steps) {
    size_t n = 0;
    in >> word >> n;
    if (word != "step") fail("expected 'step N'");
    step.resize(n);
    for (auto& c : step) {
      double qw, qx, qy, qz;
      in >> word >> c.r >> c.h >> qw >> qx >> qy >> qz >> c.t.x() >> c.t.y() >> c.t.z();
      if (word != "c") fail("expected 'c r h qw qx qy qz tx ty tz'");
      c.q = Eigen::Quaterniond(qw, qx, qy, qz).normalized();
    }
  }
  fcl::DistanceRequestd request;
  request.distance_tolerance = 1e-6;
  request.gjk_solver_type = fcl::GST_LIBCCD;
  request.enable_nearest_points = true;
  std::vector<double> times;
  std::ostringstream nearest;
  nearest.precision(17);
  for (size_t s = 0; s < steps.size(); ++s) {
    const auto& step = steps[s];
    // The objects are made once per step, as a caller that keeps them would move them.
    std::vector<std::shared_ptr<fcl::Cylinderd>> shapes;
    std::vector<fcl::Transform3d> poses;
    for (const auto& c : step) {
      shapes.push_back(std::make_shared<fcl::Cylinderd>(c.r, 2.0 * c.h));
      fcl::Transform3d pose = fcl::Transform3d::Identity();
      pose.linear() = c.q.toRotationMatrix();
      pose.translation() = c.t;
      poses.push_back(pose);
    }
    std::vector<double> distance(pairs.size());
    std::vector<double> best_times;
    for (int rep = 0; rep < reps; ++rep) {
      auto started = std::chrono::steady_clock::now();
      for (size_t k = 0; k < pairs.size(); ++k) {
        fcl::DistanceResultd result;
        distance[k] = fcl::distance(shapes[pairs[k].i].get(), poses[pairs[k].i],
                                    shapes[pairs[k].j].get(), poses[pairs[k].j], request, result);
      }
      best_times.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count());
    }
    std::sort(best_times.begin(), best_times.end());
    times.push_back(best_times[best_times.size() / 2]);
    // Per cylinder and kind, the least distance over its pairs (negative: in contact).
    std::vector<double> least(2 * step.size(), std::numeric_limits<double>::infinity());
    for (size_t k = 0; k < pairs.size(); ++k) {
      for (int c : {pairs[k].i, pairs[k].j}) {
        double& l = least[2 * c + pairs[k].kind];
        l = std::min(l, distance[k]);
      }
    }
    nearest << (s ? ",\n    [" : "\n    [");
    for (size_t k = 0; k < least.size(); ++k) {
      nearest << (k ? "," : "");
      if (std::isfinite(least[k])) nearest << least[k]; else nearest << "null";
    }
    nearest << "]";
  }
  std::vector<double> sorted = times;
  std::sort(sorted.begin(), sorted.end());
  auto at = [&](double p) { return sorted[std::min(sorted.size() - 1, size_t(p * (sorted.size() - 1) + 0.5))]; };
  std::printf("{\n  \"pairs\": %zu,\n  \"steps\": %zu,\n  \"reps\": %d,\n  \"t_pairs_ms\": {\"p50\": %.6f, \"p99\": %.6f},\n",
              pairs.size(), steps.size(), reps, at(0.5), at(0.99));
  std::printf("  \"least_by_cylinder_and_kind\": [%s\n  ]\n}\n", nearest.str().c_str());
  return 0;
}
