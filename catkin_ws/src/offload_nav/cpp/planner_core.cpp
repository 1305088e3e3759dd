// offload_nav._planner_core: Dijkstra's cost-to-go on an 8-connected grid, for the global planner.
//
// The numpy planner spent a fifth of the training env's time in vectorised relaxation sweeps; a binary
// heap in C++ computes the same exact potential about ten times faster. Edge (a, b) costs
// length * (step[a] + step[b]) / 2 (length 1 or sqrt 2; diagonals may cut corners, as navfn's do);
// cells whose step cost is >= `blocked` are never entered (the goal is always 0).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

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
    const double diag = std::sqrt(2.0);
    const int dr[8] = {0, 0, 1, -1, 1, 1, -1, -1};
    const int dc[8] = {1, -1, 0, 0, 1, -1, 1, -1};
    const double len[8] = {1.0, 1.0, 1.0, 1.0, diag, diag, diag, diag};
    using Item = std::pair<double, int64_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
    const int64_t g = goal_row * W + goal_col;
    D[g] = 0.0;
    open.emplace(0.0, g);
    while (!open.empty()) {
      const auto [d, i] = open.top();
      open.pop();
      if (d > D[i]) continue;  // a stale entry: the cell was settled cheaper
      const double ci = c[i];
      if (!(ci < blocked)) continue;  // only a blocked goal: nothing leaves it
      const int64_t r = i / W, col = i % W;
      for (int k = 0; k < 8; ++k) {
        const int64_t rr = r + dr[k], cc = col + dc[k];
        if (rr < 0 || rr >= H || cc < 0 || cc >= W) continue;
        const int64_t j = rr * W + cc;
        const double cj = c[j];
        if (!(cj < blocked)) continue;
        const double nd = d + 0.5 * len[k] * (ci + cj);
        if (nd < D[j]) {
          D[j] = nd;
          open.emplace(nd, j);
        }
      }
    }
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
