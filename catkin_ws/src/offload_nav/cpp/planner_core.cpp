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

using Array2 = py::array_t<double, py::array::c_style | py::array::forcecast>;
template <typename T>
using Array = py::array_t<T, py::array::c_style | py::array::forcecast>;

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
    // Lowers each neighbour j of i that d (i's cost-to-go) improves; push(nd, old, j) queues it.
    auto relax = [&](int64_t i, double d, auto&& push) {
      const double ci = pc[i];
      if (!(ci < blocked)) return;  // only a blocked goal: nothing leaves it
      for (int k = 0; k < 8; ++k) {
        const int64_t j = i + off[k];
        const double cj = pc[j];
        if (!(cj < blocked)) continue;
        const double nd = d + 0.5 * len[k] * (ci + cj);
        const double old = pd[j];
        if (nd < old) {
          pd[j] = nd;
          push(nd, old, j);
        }
      }
    };
    if (min_step >= 1.0 && max_step * diag * static_cast<double>(N) < 1e15) {  // bucket indices stay exact
      // Dial's buckets of width 1: every edge costs >= 1, so a cell whose cost-to-go lies in [b, b + 1)
      // is final once the buckets below b are done, and no relaxation from bucket b lands in it: the
      // order within a bucket changes nothing, and each cell's value is the same minimum over its
      // neighbours as the binary heap's (the same sums, in the same floating-point arithmetic).
      const size_t nb = static_cast<size_t>(std::ceil(diag * max_step)) + 2;
      // A bucket holds cell indices; a cell is queued once per bucket it enters (a cheaper value in
      // the same bucket updates pd only) and expanded once, with its value then (final, as above).
      std::vector<std::vector<int64_t>> bucket(nb);
      std::vector<uint8_t> done(pd.size(), 0);
      bucket[0].push_back(g);
      size_t pending = 1;
      std::vector<int64_t> work;
      // Bucket b lives in slot b mod nb; a relaxation from bucket b lands in [b, b + nb - 1), so its
      // slot is found from the current one without a division.
      size_t slot = 0;
      for (int64_t b = 0; pending > 0; ++b, slot = slot + 1 == nb ? 0 : slot + 1) {
        auto& here = bucket[slot];
        work.swap(here);
        here.clear();
        pending -= work.size();
        for (const int64_t i : work) {
          if (done[i]) continue;  // expanded from a lower bucket already
          done[i] = 1;
          relax(i, pd[i], [&](double nd, double old, int64_t j) {
            // floor by truncation: values here are >= 0 and below 1e15 (no libm call per relaxation)
            const int64_t nbk = static_cast<int64_t>(nd);
            if (old != inf && static_cast<int64_t>(old) == nbk) return;  // queued there already
            size_t sl = slot + static_cast<size_t>(nbk - b);
            if (sl >= nb) sl -= nb;
            bucket[sl].push_back(j);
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
        relax(i, d, [&](double nd, double, int64_t j) { open.emplace(nd, j); });
      }
    }
    for (int64_t r = 0; r < H; ++r)
      for (int64_t col = 0; col < W; ++col) D[r * W + col] = pd[(r + 1) * PW + col + 1];
  }
  return out;
}


// The path from `start` down the potential to its zero, as nav/global_planner.py's descent took it:
// each step to the neighbour (in the order right, left, up, down, then the diagonals) whose potential
// is lower than here and whose potential plus the edge cost (length * (here + there) * scale / 2) is
// least, the first of equal ones; it stops at a cell with no lower neighbour or after H*W steps.
py::array_t<int64_t> descend(Array2 potential, Array2 step_cost, int64_t start_row, int64_t start_col, double scale) {
  if (potential.ndim() != 2 || step_cost.ndim() != 2 || potential.shape(0) != step_cost.shape(0) ||
      potential.shape(1) != step_cost.shape(1))
    throw std::invalid_argument("descend: potential and step_cost must be 2-D arrays of one shape");
  const int64_t H = potential.shape(0), W = potential.shape(1);
  if (start_row < 0 || start_row >= H || start_col < 0 || start_col >= W)
    throw std::invalid_argument("descend: start cell outside the grid");
  const double* pot = potential.data();
  const double* step = step_cost.data();
  const double diag = std::sqrt(2.0);
  const int dr[8] = {0, 0, 1, -1, 1, 1, -1, -1};
  const int dc[8] = {1, -1, 0, 0, 1, -1, 1, -1};
  const double len[8] = {1.0, 1.0, 1.0, 1.0, diag, diag, diag, diag};
  std::vector<int64_t> cells{start_row, start_col};
  {
    py::gil_scoped_release release;
    int64_t r = start_row, c = start_col;
    const size_t limit = static_cast<size_t>(H * W);
    const double half_scale = 0.5 * scale;
    while (pot[r * W + c] > 0.0 && cells.size() / 2 <= limit) {
      const double best = pot[r * W + c];
      const double here = half_scale * step[r * W + c];
      bool found = false;
      double nv = 0.0;
      int64_t nr = 0, nc = 0;
      for (int k = 0; k < 8; ++k) {
        const int64_t rr = r + dr[k], cc = c + dc[k];
        if (rr < 0 || rr >= H || cc < 0 || cc >= W) continue;
        const double v = pot[rr * W + cc];
        if (v < best) {
          const double v2 = v + len[k] * (here + half_scale * step[rr * W + cc]);
          if (!found || v2 < nv) found = true, nv = v2, nr = rr, nc = cc;
        }
      }
      if (!found) break;
      r = nr, c = nc;
      cells.push_back(r), cells.push_back(c);
    }
  }
  const py::ssize_t n = static_cast<py::ssize_t>(cells.size() / 2);
  py::array_t<int64_t> out(std::vector<py::ssize_t>{n, 2});
  std::copy(cells.begin(), cells.end(), out.mutable_data());
  return out;
}

// In place: the planner's too-close cells (`cells`) within `passes` cells of the reachable area get a
// potential growing by `penalty` per cell inward, as nav/global_planner.py computed it with OpenCV: in
// float32, each pass every such cell takes min(its 3 x 3 neighbourhood) + penalty where that is lower
// (all from the previous pass's values), until nothing changes; then every such cell with a value
// takes it (as float32). Each pass looks only at the cells next to the previous pass's changes.
void extend_into(py::array_t<double> potential, Array<bool> cells_in, int passes, double penalty) {
  if (potential.ndim() != 2 || !(potential.flags() & py::array::c_style) || !potential.writeable())
    throw std::invalid_argument("extend_into: potential must be a writable C-contiguous 2-D array");
  if (cells_in.ndim() != 2 || cells_in.shape(0) != potential.shape(0) || cells_in.shape(1) != potential.shape(1))
    throw std::invalid_argument("extend_into: cells must have the potential's shape");
  const int64_t H = potential.shape(0), W = potential.shape(1), N = H * W;
  double* pot = potential.mutable_data();
  const bool* cells = cells_in.data();
  py::gil_scoped_release release;
  const float far = 1e30f, half = far * 0.5f, pen = static_cast<float>(penalty);
  std::vector<float> ext(static_cast<size_t>(N));
  for (int64_t i = 0; i < N; ++i) ext[i] = std::isfinite(pot[i]) ? static_cast<float>(pot[i]) : far;
  std::vector<int64_t> todo, changed;
  for (int64_t i = 0; i < N; ++i)
    if (cells[i]) todo.push_back(i);
  std::vector<std::pair<int64_t, float>> updates;
  std::vector<uint8_t> queued(static_cast<size_t>(N), 0);
  for (int p = 0; p < passes && !todo.empty(); ++p) {
    updates.clear();
    for (const int64_t i : todo) {
      const int64_t r = i / W, c = i % W;
      float m = far;  // outside the grid: far (OpenCV's constant border)
      for (int64_t rr = std::max<int64_t>(0, r - 1); rr <= std::min(H - 1, r + 1); ++rr)
        for (int64_t cc = std::max<int64_t>(0, c - 1); cc <= std::min(W - 1, c + 1); ++cc)
          m = std::min(m, ext[rr * W + cc]);
      const float cand = m + pen;
      if (cand < ext[i] && cand < half) updates.emplace_back(i, cand);
    }
    for (const auto& [i, v] : updates) ext[i] = v;
    // the next pass: the cells next to a change
    todo.clear();
    for (const auto& [i, v] : updates) {
      const int64_t r = i / W, c = i % W;
      for (int64_t rr = std::max<int64_t>(0, r - 1); rr <= std::min(H - 1, r + 1); ++rr)
        for (int64_t cc = std::max<int64_t>(0, c - 1); cc <= std::min(W - 1, c + 1); ++cc) {
          const int64_t j = rr * W + cc;
          if (cells[j] && !queued[j]) queued[j] = 1, todo.push_back(j);
        }
    }
    for (const int64_t j : todo) queued[j] = 0;
  }
  for (int64_t i = 0; i < N; ++i)
    if (cells[i] && ext[i] < half) pot[i] = static_cast<double>(ext[i]);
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
  m.def("descend", &descend, py::arg("potential"), py::arg("step_cost"), py::arg("start_row"), py::arg("start_col"),
        py::arg("scale"),
        "(K, 2) cells (row, col) from the start down the potential to its zero by steepest descent (see "
        "nav/global_planner.py's descend).");
  m.def("extend_into", &extend_into, py::arg("potential"), py::arg("cells"), py::arg("passes"), py::arg("penalty"),
        "In place: cells (bool, the potential's shape) within `passes` cells of finite potential get it "
        "grown by `penalty` per cell inward, in float32 (see nav/global_planner.py's _extend_into).");
}
