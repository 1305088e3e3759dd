// offload_nav._planner_core: Dijkstra's cost-to-go on an 8-connected grid, for the global planner.
//
// The numpy planner spent a fifth of the training env's time in vectorised relaxation sweeps; in C++
// the same exact potential takes a binary heap about a tenth of that, and Dial's buckets (edges cost >= 1
// whenever every step cost is >= 1, the planner's case) half again. Edge (a, b) costs
// length * (step[a] + step[b]) / 2 (length 1 or sqrt 2; diagonals may cut corners, as navfn's do);
// cells whose step cost is >= `blocked` are never entered (the goal is always 0).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <queue>
#include <stdexcept>
#include <utility>
#include <vector>

namespace py = pybind11;

namespace {

py::array_t<double> cost_to_go(py::array_t<double, py::array::c_style | py::array::forcecast> step,
                               int goal_row, int goal_col, double blocked) {
  if (step.ndim() != 2) throw std::invalid_argument("cost_to_go: step_cost must be a 2-D array");
  const int64_t H = step.shape(0), W = step.shape(1);
  if (goal_row < 0 || goal_row >= H || goal_col < 0 || goal_col >= W)
    throw std::invalid_argument("cost_to_go: goal cell outside the grid");
  const double inf = std::numeric_limits<double>::infinity();
  py::array_t<double> out({H, W});
  const double* c = step.data();
  double* D = out.mutable_data();
  {
    py::gil_scoped_release release;
    const int64_t N = H * W;
    for (int64_t i = 0; i < N; ++i) D[i] = inf;
    // The grid inside a frame of blocked cells: neighbours are fixed index offsets, no bounds checks.
    const int64_t PW = W + 2;
    std::vector<double> pc(static_cast<size_t>((H + 2) * PW), inf);
    double min_step = inf, max_step = 0.0;
    for (int64_t r = 0; r < H; ++r)
      for (int64_t col = 0; col < W; ++col) {
        const double ci = c[r * W + col];
        pc[(r + 1) * PW + col + 1] = ci;
        if (ci < blocked) min_step = std::min(min_step, ci), max_step = std::max(max_step, ci);
      }
    std::vector<double> pd(pc.size(), inf);
    const double diag = std::sqrt(2.0);
    const int64_t off[8] = {1, -1, PW, -PW, PW + 1, PW - 1, -PW + 1, -PW - 1};
    const double len[8] = {1.0, 1.0, 1.0, 1.0, diag, diag, diag, diag};
    const int64_t g = (goal_row + 1) * PW + goal_col + 1;
    pd[g] = 0.0;
    auto relax = [&](int64_t i, double d, auto&& push) {
      const double ci = pc[i];
      if (!(ci < blocked)) return;  // only a blocked goal: nothing leaves it
      for (int k = 0; k < 8; ++k) {
        const int64_t j = i + off[k];
        const double cj = pc[j];
        if (!(cj < blocked)) continue;
        const double nd = d + 0.5 * len[k] * (ci + cj);
        if (nd < pd[j]) {
          pd[j] = nd;
          push(nd, j);
        }
      }
    };
    if (min_step >= 1.0 && max_step * diag * static_cast<double>(N) < 1e15) {  // bucket indices stay exact
      // Dial's buckets of width 1: every edge costs >= 1, so a cell whose cost-to-go lies in [b, b + 1)
      // is final once the buckets below b are done, and no relaxation from bucket b lands in it: the
      // order within a bucket changes nothing, and each cell's value is the same minimum over its
      // neighbours as the binary heap's (the same sums, in the same floating-point arithmetic).
      const size_t nb = static_cast<size_t>(std::ceil(diag * max_step)) + 2;
      std::vector<std::vector<std::pair<double, int64_t>>> bucket(nb);
      bucket[0].emplace_back(0.0, g);
      size_t pending = 1;
      std::vector<std::pair<double, int64_t>> work;
      for (int64_t b = 0; pending > 0; ++b) {
        auto& here = bucket[static_cast<size_t>(b) % nb];
        work.swap(here);
        here.clear();
        pending -= work.size();
        for (const auto& [d, i] : work) {
          if (d > pd[i]) continue;  // a stale entry: the cell was settled cheaper
          relax(i, d, [&](double nd, int64_t j) {
            bucket[static_cast<size_t>(std::floor(nd)) % nb].emplace_back(nd, j);
            ++pending;
          });
        }
        work.clear();
      }
    } else {
      using Item = std::pair<double, int64_t>;
      std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
      open.emplace(0.0, g);
      while (!open.empty()) {
        const auto [d, i] = open.top();
        open.pop();
        if (d > pd[i]) continue;  // a stale entry: the cell was settled cheaper
        relax(i, d, [&](double nd, int64_t j) { open.emplace(nd, j); });
      }
    }
    for (int64_t r = 0; r < H; ++r)
      for (int64_t col = 0; col < W; ++col) D[r * W + col] = pd[(r + 1) * PW + col + 1];
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_planner_core, m) {
  m.doc() = "Dijkstra cost-to-go on an 8-connected grid (offload_nav's global planner)";
  // numpy's C API looked up at import, not lazily from whichever thread comes first: pybind11 < 2.12
  // does that inside a function-local static, which deadlocks threads meeting there (see slam_core)
  py::detail::npy_api::get();
  m.def("cost_to_go", &cost_to_go, py::arg("step_cost"), py::arg("goal_row"), py::arg("goal_col"),
        py::arg("blocked"),
        "Cheapest cost-to-go from (goal_row, goal_col) of every cell of step_cost (H, W) float64: edge "
        "(a, b) costs length * (step[a] + step[b]) / 2; cells with step >= blocked are not entered; "
        "inf where unreachable.");
}
