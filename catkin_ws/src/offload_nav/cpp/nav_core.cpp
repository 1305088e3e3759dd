// offload_nav._nav_core: the DWA local planner's trajectory scoring, for nav/dwa.py.
//
// The numpy version spent ~2 ms per control cycle (40 % of the training env) in a dozen array passes
// over N samples x T poses. Here one pass per pose does the same arithmetic, in the same order, as
// nav/dwa.py's rollout, Costmap.footprint_collides / cost_at and Plan.distance_to_path / _to_goal (the
// tests compare the two). sin and cos of the heading depend on (w, t) only, not v, so they are taken
// once per distinct angular velocity and time instead of once per pose.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

// The baseline x86-64 target has no floor instruction: std::floor is a libm call, two per simulated
// pose in the trajectory scoring. Its SSE4.1 and AVX2 clones (picked when the module loads, by the
// CPU) have one, and vectorise the scoring's first pass (no-trapping-math lets GCC vectorise floor; it
// changes no value). The fusion rule gets an AVX2 clone. The clones compile from one source and floor is
// exact in each, so they agree bit for bit. Other targets and older compilers build the default only.
#if defined(__x86_64__) && ((defined(__clang__) && __clang_major__ >= 14) || (!defined(__clang__) && defined(__GNUC__) && __GNUC__ >= 6))
#define OFFLOAD_NAV_AVX2_CLONE __attribute__((target_clones("avx2", "default"), optimize("tree-vectorize")))
#define OFFLOAD_NAV_AVX2_SSE41_CLONE \
  __attribute__((target_clones("avx2", "sse4.1", "default"), optimize("tree-vectorize", "no-trapping-math")))
#else
#define OFFLOAD_NAV_AVX2_CLONE
#define OFFLOAD_NAV_AVX2_SSE41_CLONE
#endif

namespace {

template <typename T>
using Array = py::array_t<T, py::array::c_style | py::array::forcecast>;

// A lattice of cells: origin, resolution and size, with numpy's floor-and-clip cell lookup.
struct Lattice {
  double ox, oy, res;
  int64_t h, w;
  // (row, col) clipped into the grid; returns whether the point lies inside (inlined: called in
  // dwa_score's clones, where floor is an instruction, not a libm call)
  __attribute__((always_inline)) bool cell(double x, double y, int64_t& row, int64_t& col) const {
    return clip(static_cast<int64_t>(std::floor((y - oy) / res)), static_cast<int64_t>(std::floor((x - ox) / res)),
                row, col);
  }
  // an unclipped (row, col) clipped into the grid; returns whether it lies inside
  __attribute__((always_inline)) bool clip(int64_t row_in, int64_t col_in, int64_t& row, int64_t& col) const {
    const bool inside = row_in >= 0 && row_in < h && col_in >= 0 && col_in < w;
    row = std::min(std::max<int64_t>(row_in, 0), h - 1);
    col = std::min(std::max<int64_t>(col_in, 0), w - 1);
    return inside;
  }
};

// A trajectory's pose at time t: a straight line (v t along the start heading (c0, s0)) or an arc of
// radius v / w (sn, cs: sin and cos of its heading at t). One place for the arithmetic, which the
// scoring's two passes and the end pose must share bit for bit.
// (always_inline: a call, under other options than the clones', would stop GCC vectorising the passes)
#define OFFLOAD_NAV_INLINE inline __attribute__((always_inline))
#define OFFLOAD_NAV_LAMBDA_INLINE __attribute__((always_inline))
OFFLOAD_NAV_INLINE double straight_coord(double x0, double v, double t, double dir) { return x0 + v * t * dir; }
OFFLOAD_NAV_INLINE double arc_x(double x0, double radius, double sn, double s0) { return x0 + radius * (sn - s0); }
OFFLOAD_NAV_INLINE double arc_y(double y0, double radius, double cs, double c0) { return y0 - radius * (cs - c0); }

// The floor()ed cells (as Lattice::cell computes them, before the integer conversion) of the poses
// of one straight trajectory, then of one arc, at every time: branch-free loops the compiler
// vectorises in dwa_score's AVX2 and SSE4.1 clones.
OFFLOAD_NAV_INLINE void straight_cells(double x, double y, double v, double c0, double s0,
                                      const double* __restrict t, int64_t T, const Lattice& cm,
                                      double* __restrict col, double* __restrict row) {
  const double ox = cm.ox, oy = cm.oy, res = cm.res;
  for (int64_t k = 0; k < T; ++k) {
    col[k] = std::floor((straight_coord(x, v, t[k], c0) - ox) / res);
    row[k] = std::floor((straight_coord(y, v, t[k], s0) - oy) / res);
  }
}

OFFLOAD_NAV_INLINE void arc_cells(double x, double y, double radius, double s0, double c0,
                                 const double* __restrict sn, const double* __restrict cs, int64_t T,
                                 const Lattice& cm, double* __restrict col, double* __restrict row) {
  const double ox = cm.ox, oy = cm.oy, res = cm.res;
  for (int64_t k = 0; k < T; ++k) {
    col[k] = std::floor((arc_x(x, radius, sn[k], s0) - ox) / res);
    row[k] = std::floor((arc_y(y, radius, cs[k], c0) - oy) / res);
  }
}

Lattice lattice_of(const py::array& a, double ox, double oy, double res, const char* what) {
  if (a.ndim() != 2) throw std::invalid_argument(std::string("dwa_score: ") + what + " must be 2-D");
  if (!(res > 0.0)) throw std::invalid_argument(std::string("dwa_score: ") + what + " resolution must be > 0");
  return Lattice{ox, oy, res, static_cast<int64_t>(a.shape(0)), static_cast<int64_t>(a.shape(1))};
}

// dwa_local_planner's critics for one sample, with numpy's arithmetic of the Python version: the path
// critic in float32 (the planner's path distances are float32 and numpy keeps that type for float32
// array * Python float), the others in float64, summed path + goal + occ + extra. One definition for
// dwa_critics and for dwa_score's bound, which must agree with it bit for bit.
struct CriticWeights {
  float path_weight;
  double goal_weight, occdist_scale, twirling_scale, speed_bias, max_vel_x, max_vel_trans, min_vel_trans,
      min_vel_theta;
  static CriticWeights of(double path_distance_bias, double goal_distance_bias, double occdist_scale,
                          double twirling_scale, double speed_bias, double max_vel_x, double max_vel_trans,
                          double min_vel_trans, double min_vel_theta) {
    return CriticWeights{static_cast<float>(0.5 * path_distance_bias), 0.5 * goal_distance_bias, occdist_scale,
                         twirling_scale, speed_bias, max_vel_x, max_vel_trans, min_vel_trans, min_vel_theta};
  }
  float path(double pe, double pf) const { return path_weight * (static_cast<float>(pe) + static_cast<float>(pf)); }
  double goal(double ge, double gf) const { return goal_weight * (ge + gf); }
  double extra(double v, double w) const { return twirling_scale * std::fabs(w) + speed_bias * (1.0 - v / max_vel_x); }
  double total(float p, double g, double occc, double e) const { return ((static_cast<double>(p) + g) + occc) + e; }
  // valid apart from collision and a finite total
  bool admissible(double v, double w) const {
    const bool too_slow = std::fabs(v) < min_vel_trans && std::fabs(w) < min_vel_theta;
    return std::fabs(v) <= max_vel_trans + 1e-9 && !too_slow;
  }
};

OFFLOAD_NAV_AVX2_SSE41_CLONE
py::tuple dwa_score(double x, double y, double yaw, Array<double> v_in, Array<double> w_in,
                    Array<double> times_in, int steps, double forward_point_distance, bool score_front,
                    Array<uint8_t> cost_in, double cost_ox, double cost_oy, double cost_res, int unknown_cost,
                    int mode, Array<bool> stack_in, int64_t stack_r0, int64_t stack_c0,
                    py::object potential_obj, py::object path_distance_obj, double path_far,
                    double plan_ox, double plan_oy, double plan_res, py::object critics_obj) {
  if (v_in.ndim() != 1 || w_in.ndim() != 1 || v_in.shape(0) != w_in.shape(0))
    throw std::invalid_argument("dwa_score: v and w must be 1-D arrays of one length");
  if (times_in.ndim() != 1) throw std::invalid_argument("dwa_score: times must be 1-D");
  const int64_t N = v_in.shape(0), T = times_in.shape(0);
  if (steps < 1 || steps > T) throw std::invalid_argument("dwa_score: need 1 <= steps <= len(times)");
  if (mode < 0 || mode > 1) throw std::invalid_argument("dwa_score: mode is 0 (footprint stack) or 1 (centre)");
  const Lattice cm = lattice_of(cost_in, cost_ox, cost_oy, cost_res, "cost");
  int64_t bins = 0, sh = 0, sw = 0;
  if (mode == 0) {
    if (stack_in.ndim() != 3) throw std::invalid_argument("dwa_score: stack must be (bins, h, w)");
    bins = stack_in.shape(0), sh = stack_in.shape(1), sw = stack_in.shape(2);
    if (bins < 1) throw std::invalid_argument("dwa_score: stack has no heading bins");
  }
  const bool have_plan = !potential_obj.is_none() && !path_distance_obj.is_none();
  Array<double> potential_in;
  Array<float> path_in;  // the planner's float32 (no per-call conversion of the whole grid)
  Lattice pl{plan_ox, plan_oy, plan_res, 0, 0};
  double far = 0.0;
  if (have_plan) {
    potential_in = potential_obj.cast<Array<double>>();
    path_in = path_distance_obj.cast<Array<float>>();
    pl = lattice_of(potential_in, plan_ox, plan_oy, plan_res, "potential");
    if (path_in.ndim() != 2 || path_in.shape(0) != pl.h || path_in.shape(1) != pl.w)
      throw std::invalid_argument("dwa_score: path_distance must have the potential's shape");
    far = path_far;
  }
  // With the critics' weights, a bound: a sample's cost is at least its cost with occ = 0 (occdist_scale
  // >= 0, and float addition is monotone), so samples are rolled out in the order of that bound, and
  // once it exceeds the best cost found the rest cannot win (ties: the lowest index, as argmin).
  const bool prune = !critics_obj.is_none();
  CriticWeights cw{};
  if (prune) {
    std::vector<double> k;
    for (const auto& item : critics_obj.cast<py::sequence>()) k.push_back(item.cast<double>());
    if (k.size() != 9)
      throw std::invalid_argument("dwa_score: critics is (path_distance_bias, goal_distance_bias, occdist_scale, "
                                  "twirling_scale, speed_bias, max_vel_x, max_vel_trans, min_vel_trans, "
                                  "min_vel_theta)");
    if (!(k[2] >= 0.0)) throw std::invalid_argument("dwa_score: pruning needs occdist_scale >= 0");
    cw = CriticWeights::of(k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8]);
  }
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double* v = v_in.data();
  const double* w = w_in.data();
  const double* t = times_in.data();
  const uint8_t* cost = cost_in.data();
  const bool* stack = mode == 0 ? stack_in.data() : nullptr;
  const double* potential = have_plan ? potential_in.data() : nullptr;
  const float* path = have_plan ? path_in.data() : nullptr;

  // an explicit shape: array_t(N) with an int64_t N gave stride-0 arrays with this pybind11
  const std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(N)};
  py::array_t<bool> collides_out(shape), scored_out(shape);
  py::array_t<double> occ_out(shape), path_end_out(shape), goal_end_out(shape), path_front_out(shape),
      goal_front_out(shape);
  bool* collides = collides_out.mutable_data();
  bool* scored = scored_out.mutable_data();
  double* occ = occ_out.mutable_data();
  double *path_end = path_end_out.mutable_data(), *goal_end = goal_end_out.mutable_data();
  double *path_front = path_front_out.mutable_data(), *goal_front = goal_front_out.mutable_data();
  bool out_of_window = false;
  {
    py::gil_scoped_release release;
    const double s0 = std::sin(yaw), c0 = std::cos(yaw);
    const double bin_width = 2.0 * M_PI / static_cast<double>(bins > 0 ? bins : 1);
    const int64_t e = steps - 1;  // the end pose
    // Per distinct w (the window's samples repeat each w per v, in one order: the next sample's w is
    // looked for after the last one found, not hashed): sin and cos of the end heading yaw + w t[e]; and,
    // once a sample with that w is rolled out, sin, cos and the heading bin at every time.
    struct Heading {
      double w, end_sin, end_cos;
      std::vector<double> sin, cos;
      std::vector<int64_t> bin;
    };
    std::vector<Heading> headings;
    std::vector<size_t> heading_of(N);
    size_t last_w = 0;
    for (int64_t n = 0; n < N; ++n) {
      const double wn = w[n];
      size_t wi = headings.size();
      for (size_t j = 0; j < headings.size(); ++j) {
        size_t cand = last_w + 1 + j;  // (last_w + 1 + j) mod the count, without a division
        if (cand >= headings.size()) cand -= headings.size();
        if (headings[cand].w == wn) {
          wi = cand;
          break;
        }
      }
      if (wi == headings.size()) {
        const double th = yaw + wn * t[e];
        headings.push_back(Heading{wn, std::sin(th), std::cos(th), {}, {}, {}});
      }
      heading_of[n] = last_w = wi;
    }
    std::vector<double> col_f(T), row_f(T);  // a sample's poses' cells, floor()ed (pass one)
    auto plan_lookup = [&](double px, double py_, double& to_path, double& to_goal) OFFLOAD_NAV_LAMBDA_INLINE {
      if (!have_plan) {
        to_path = to_goal = inf;
        return;
      }
      int64_t r, c;
      const bool in = pl.cell(px, py_, r, c);
      to_path = in ? static_cast<double>(path[r * pl.w + c]) : far;
      to_goal = in ? potential[r * pl.w + c] : inf;
    };
    // The plan terms at the end pose and the forward point (no rollout needed: the end pose is exact).
    auto score_ends = [&](int64_t n) OFFLOAD_NAV_LAMBDA_INLINE {
      const double vn = v[n], wn = w[n];
      const bool straight = std::fabs(wn) < 1e-6;
      const double radius = vn / (straight ? 1.0 : wn);
      const Heading& hd = headings[heading_of[n]];
      const double ec = hd.end_cos, es = hd.end_sin;
      const double ex = straight ? straight_coord(x, vn, t[e], c0) : arc_x(x, radius, es, s0);
      const double ey = straight ? straight_coord(y, vn, t[e], s0) : arc_y(y, radius, ec, c0);
      plan_lookup(ex, ey, path_end[n], goal_end[n]);
      if (score_front) {
        const double fx = ex + forward_point_distance * ec;
        const double fy = ey + forward_point_distance * es;
        double gf;
        plan_lookup(fx, fy, path_front[n], gf);
        goal_front[n] = std::isfinite(gf) ? gf : goal_end[n];
      } else {
        path_front[n] = path_end[n];
        goal_front[n] = goal_end[n];
      }
    };
    // Rolls sample n out to its first collision: collides[n] and occ[n] (the highest cost over the first
    // `steps` poses); a colliding sample's terms are NaN. Pass one, over every pose (vectorised: no
    // branch, no lookup): the cells. Pass two walks them in order with the lookups.
    auto roll_out = [&](int64_t n) OFFLOAD_NAV_LAMBDA_INLINE {
      scored[n] = true;
      const double vn = v[n], wn = w[n];
      const bool straight = std::fabs(wn) < 1e-6;
      const double radius = vn / (straight ? 1.0 : wn);
      Heading& hd = headings[heading_of[n]];
      if (hd.sin.empty()) {
        hd.sin.resize(T), hd.cos.resize(T), hd.bin.resize(T);
        for (int64_t k = 0; k < T; ++k) {
          const double th = yaw + wn * t[k];
          hd.sin[k] = std::sin(th), hd.cos[k] = std::cos(th);
          // the heading bin (numpy's rint: half to even, then mod), also a function of (w, t) only
          hd.bin[k] = bins > 0 ? ((static_cast<int64_t>(std::nearbyint(th / bin_width)) % bins) + bins) % bins : 0;
        }
      }
      if (straight)
        straight_cells(x, y, vn, c0, s0, t, T, cm, col_f.data(), row_f.data());
      else
        arc_cells(x, y, radius, s0, c0, hd.sin.data(), hd.cos.data(), T, cm, col_f.data(), row_f.data());
      bool hit = false;
      uint8_t worst = 0;
      for (int64_t k = 0; k < T; ++k) {
        int64_t r, c;
        const bool in = cm.clip(static_cast<int64_t>(row_f[k]), static_cast<int64_t>(col_f[k]), r, c);
        if (k < steps) {
          const uint8_t cc = in ? cost[r * cm.w + c] : static_cast<uint8_t>(unknown_cost);
          worst = std::max(worst, cc);
        }
        if (!in) continue;
        if (mode == 1) {
          hit = cost[r * cm.w + c] >= 253;
        } else {
          const int64_t rr = r - stack_r0, ccol = c - stack_c0;
          if (rr < 0 || rr >= sh || ccol < 0 || ccol >= sw) {
            out_of_window = true;
            break;
          }
          hit = stack[(hd.bin[k] * sh + rr) * sw + ccol];
        }
        if (hit) break;  // invalid whatever it scores: the rest of it is not needed
      }
      collides[n] = hit;
      if (hit) {
        occ[n] = path_end[n] = goal_end[n] = path_front[n] = goal_front[n] = nan;
        return;
      }
      occ[n] = static_cast<double>(worst);
    };
    if (!prune) {
      for (int64_t n = 0; n < N && !out_of_window; ++n) {
        roll_out(n);
        if (!collides[n]) score_ends(n);
      }
    } else {
      std::fill(scored, scored + N, false);
      std::fill(collides, collides + N, false);
      std::fill(occ, occ + N, nan);
      std::vector<double> bound(N);
      std::vector<int64_t> order;
      order.reserve(N);
      for (int64_t n = 0; n < N; ++n) {
        score_ends(n);
        const float p = cw.path(path_end[n], path_front[n]);
        bound[n] = cw.total(p, cw.goal(goal_end[n], goal_front[n]), 0.0, cw.extra(v[n], w[n]));
        if (cw.admissible(v[n], w[n]) && std::isfinite(bound[n])) order.push_back(n);
      }
      // a heap, not a sort: usually the first sample or two settle it
      const auto later = [&](int64_t a, int64_t b) { return bound[a] > bound[b] || (bound[a] == bound[b] && a > b); };
      std::make_heap(order.begin(), order.end(), later);
      int64_t best = -1;
      double best_cost = inf;
      while (!order.empty()) {
        std::pop_heap(order.begin(), order.end(), later);
        const int64_t n = order.back();
        order.pop_back();
        if (best >= 0 && (bound[n] > best_cost || (bound[n] == best_cost && n > best))) break;
        roll_out(n);  // a sample that does not collide keeps its plan terms
        if (out_of_window) break;
        if (collides[n]) continue;
        const double total = cw.total(cw.path(path_end[n], path_front[n]), cw.goal(goal_end[n], goal_front[n]),
                                      cw.occdist_scale * occ[n], cw.extra(v[n], w[n]));
        if (std::isfinite(total) && (total < best_cost || (total == best_cost && n < best))) best = n, best_cost = total;
      }
      // No valid sample: every one is rolled out, as without the bound (the caller's fallbacks ask
      // whether every sample collides).
      if (best < 0)
        for (int64_t n = 0; n < N && !out_of_window; ++n) {
          if (scored[n]) continue;
          roll_out(n);
        }
      // Samples not rolled out keep their plan terms; occ NaN makes their cost in dwa_critics NaN, so
      // they are invalid there (inf), never chosen.
    }
  }
  if (out_of_window)
    throw std::out_of_range("dwa_score: a trajectory leaves the collision stack's window (the caller must "
                            "build the window over every pose reachable within the horizon)");
  return py::make_tuple(collides_out, occ_out, path_end_out, goal_end_out, path_front_out, goal_front_out,
                        scored_out);
}

// The dynamic window's samples, as nav/dwa.py built them with numpy: np.linspace's values (i * step +
// start, the last exactly stop), vth = 0 added when the window holds it and no sample is 0, and the
// (v, w) grid in meshgrid(indexing="ij") order, v major.
py::array_t<double> dwa_samples(double lo_v, double hi_v, double lo_w, double hi_w, int nv, int nw) {
  if (nv < 1 || nw < 1) throw std::invalid_argument("dwa_samples: need at least one sample per axis");
  auto linspace = [](double lo, double hi, int n) {
    std::vector<double> out(n);
    if (n == 1) {
      out[0] = 0.5 * (lo + hi);
      return out;
    }
    const double step = (hi - lo) / static_cast<double>(n - 1);
    for (int i = 0; i < n; ++i) out[i] = static_cast<double>(i) * step + lo;
    out[n - 1] = hi;
    return out;
  };
  const std::vector<double> vs = linspace(lo_v, hi_v, nv);
  std::vector<double> ws = linspace(lo_w, hi_w, nw);
  if (lo_w <= 0.0 && 0.0 <= hi_w && std::find(ws.begin(), ws.end(), 0.0) == ws.end()) ws.push_back(0.0);
  const py::ssize_t n = static_cast<py::ssize_t>(vs.size() * ws.size());
  py::array_t<double> out(std::vector<py::ssize_t>{n, 2});
  double* o = out.mutable_data();
  for (double v : vs)
    for (double w : ws) *o++ = v, *o++ = w;
  return out;
}

// dwa_local_planner's critics over the scored samples (CriticWeights) and the choice.
py::tuple dwa_critics(Array<double> v_in, Array<double> w_in, Array<bool> collides_in, Array<double> occ_in,
                      Array<double> path_end_in, Array<double> goal_end_in, Array<double> path_front_in,
                      Array<double> goal_front_in, double path_distance_bias, double goal_distance_bias,
                      double occdist_scale, double twirling_scale, double speed_bias, double max_vel_x,
                      double max_vel_trans, double min_vel_trans, double min_vel_theta) {
  const int64_t N = v_in.shape(0);
  for (const py::array* a : {static_cast<const py::array*>(&w_in), static_cast<const py::array*>(&collides_in),
                             static_cast<const py::array*>(&occ_in), static_cast<const py::array*>(&path_end_in),
                             static_cast<const py::array*>(&goal_end_in),
                             static_cast<const py::array*>(&path_front_in),
                             static_cast<const py::array*>(&goal_front_in)})
    if (a->ndim() != 1 || a->shape(0) != N) throw std::invalid_argument("dwa_critics: arrays of one length expected");
  const std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(N)};
  py::array_t<double> costs_out(shape), goal_out(shape), occ_out(shape), extra_out(shape);
  py::array_t<float> path_out(shape);
  py::array_t<bool> valid_out(shape);
  const double *v = v_in.data(), *w = w_in.data(), *occ = occ_in.data();
  const double *pe = path_end_in.data(), *ge = goal_end_in.data(), *pf = path_front_in.data(),
               *gf = goal_front_in.data();
  const bool* collides = collides_in.data();
  double *costs = costs_out.mutable_data(), *goal = goal_out.mutable_data(), *occc = occ_out.mutable_data(),
         *extra = extra_out.mutable_data();
  float* path = path_out.mutable_data();
  bool* valid = valid_out.mutable_data();
  const CriticWeights cw = CriticWeights::of(path_distance_bias, goal_distance_bias, occdist_scale, twirling_scale,
                                             speed_bias, max_vel_x, max_vel_trans, min_vel_trans, min_vel_theta);
  const double inf = std::numeric_limits<double>::infinity();
  int64_t best = -1;
  for (int64_t n = 0; n < N; ++n) {
    path[n] = cw.path(pe[n], pf[n]);
    goal[n] = cw.goal(ge[n], gf[n]);
    occc[n] = cw.occdist_scale * occ[n];
    extra[n] = cw.extra(v[n], w[n]);
    const double total = cw.total(path[n], goal[n], occc[n], extra[n]);
    valid[n] = !collides[n] && std::isfinite(total) && cw.admissible(v[n], w[n]);
    costs[n] = valid[n] ? total : inf;
    if (valid[n] && (best < 0 || costs[n] < costs[best])) best = n;  // the first of equal minima, as argmin
  }
  return py::make_tuple(costs_out, valid_out, best, path_out, goal_out, occ_out, extra_out);
}

// One row of the fusion rule, branch-free so that it vectorises (an AVX2 clone where the CPU has it:
// integer arithmetic, the same result): confidence |v - 50| for a known cell, -1 for unknown (< 0).
OFFLOAD_NAV_AVX2_CLONE
void fuse_row(int8_t* out, const int8_t* cloud, int64_t n) {
  for (int64_t k = 0; k < n; ++k) {
    const int16_t a = out[k], b = cloud[k];
    const int16_t ca = a < 0 ? int16_t(-1) : static_cast<int16_t>(a > 50 ? a - 50 : 50 - a);
    const int16_t cb = b < 0 ? int16_t(-1) : static_cast<int16_t>(b > 50 ? b - 50 : 50 - b);
    out[k] = cb > ca ? cloud[k] : out[k];
  }
}

// The map fusion's rule over a block (nav/fusion.py): where the cloud knows a cell the robot does not,
// or is more confident (|v - 50| larger), the cloud's value replaces the robot's, in place.
void fuse_block(py::array_t<int8_t> out, int64_t row0, int64_t col0, Array<int8_t> cloud_in) {
  if (out.ndim() != 2 || cloud_in.ndim() != 2) throw std::invalid_argument("fuse_block: 2-D arrays expected");
  if (!(out.flags() & py::array::c_style)) throw std::invalid_argument("fuse_block: out must be C-contiguous");
  const int64_t H = out.shape(0), W = out.shape(1), h = cloud_in.shape(0), w = cloud_in.shape(1);
  if (row0 < 0 || col0 < 0 || row0 + h > H || col0 + w > W)
    throw std::invalid_argument("fuse_block: the block does not fit in out");
  int8_t* o = out.mutable_data();
  const int8_t* c = cloud_in.data();
  py::gil_scoped_release release;
  for (int64_t r = 0; r < h; ++r) fuse_row(o + (row0 + r) * W + col0, c + r * w, w);
}


// The footprint's configuration-space stack over rows [r0, r1) x cols [c0, c1) of the costmap: for each
// heading bin k, whether some lethal cell lies under kernel k centred on the cell, which is cv2.dilate's
// result (anchor at the centre, nothing lethal beyond the grid) that nav/costmap.py computed one bin at
// a time. Here each lethal cell near a window row is visited once: every kernel offset carries the bits
// of the kernels holding it, OR-ed into the cells the lethal cell reaches. With an even bin count only
// the first half is given (a rectangle is symmetric under a half turn) and bin k >= n/2 copies k - n/2.
py::array_t<bool> footprint_stack(Array<bool> lethal_in, int64_t r0, int64_t c0, int64_t r1, int64_t c1,
                                  Array<uint8_t> kernels_in, int64_t bins) {
  if (lethal_in.ndim() != 2) throw std::invalid_argument("footprint_stack: lethal must be 2-D");
  if (kernels_in.ndim() != 3 || kernels_in.shape(1) != kernels_in.shape(2) || kernels_in.shape(1) % 2 != 1)
    throw std::invalid_argument("footprint_stack: kernels must be (k, 2R+1, 2R+1)");
  const int64_t H = lethal_in.shape(0), W = lethal_in.shape(1);
  const int64_t nk = kernels_in.shape(0), K = kernels_in.shape(1), R = K / 2;
  if (bins < 1 || !(nk == bins || (bins % 2 == 0 && nk == bins / 2)))
    throw std::invalid_argument("footprint_stack: give one kernel per bin, or the first half of an even count");
  if (r0 < 0 || c0 < 0 || r1 > H || c1 > W || r0 > r1 || c0 > c1)
    throw std::invalid_argument("footprint_stack: window outside the grid");
  const int64_t h = r1 - r0, w = c1 - c0;
  py::array_t<bool> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(bins), static_cast<py::ssize_t>(h),
                                                  static_cast<py::ssize_t>(w)});
  bool* o = out.mutable_data();
  const bool* L = lethal_in.data();
  const uint8_t* ker = kernels_in.data();
  {
    py::gil_scoped_release release;
    const int64_t words = (nk + 63) / 64;
    // bits[(dy * K + dx) * words + j]: the kernels (64 per word) holding offset (dy - R, dx - R)
    std::vector<uint64_t> bits(static_cast<size_t>(K * K * words), 0);
    for (int64_t k = 0; k < nk; ++k)
      for (int64_t i = 0; i < K * K; ++i)
        if (ker[k * K * K + i]) bits[i * words + k / 64] |= uint64_t(1) << (k % 64);
    std::vector<uint64_t> acc(static_cast<size_t>(w * words));
    const int64_t lo = std::max<int64_t>(0, c0 - R), hi = std::min<int64_t>(W, c1 + R);
    for (int64_t y = r0; y < r1; ++y) {
      std::fill(acc.begin(), acc.end(), 0);
      bool any = false;
      for (int64_t dy = -R; dy <= R; ++dy) {
        const int64_t yy = y + dy;
        if (yy < 0 || yy >= H) continue;
        const bool* row = L + yy * W;
        for (int64_t xx = lo; xx < hi; ++xx) {
          if (!row[xx]) continue;
          any = true;
          // the window cells x with |xx - x| <= R: offset dx = xx - x
          const int64_t x_lo = std::max(c0, xx - R), x_hi = std::min(c1 - 1, xx + R);
          const uint64_t* brow = bits.data() + ((dy + R) * K) * words;
          for (int64_t x = x_lo; x <= x_hi; ++x) {
            const uint64_t* b = brow + (xx - x + R) * words;
            uint64_t* a = acc.data() + (x - c0) * words;
            for (int64_t j = 0; j < words; ++j) a[j] |= b[j];
          }
        }
      }
      for (int64_t k = 0; k < bins; ++k) {
        bool* dst = o + (k * h + (y - r0)) * w;
        const int64_t kk = k < nk ? k : k - nk;
        if (!any) {
          std::fill(dst, dst + w, false);
          continue;
        }
        const uint64_t bit = uint64_t(1) << (kk % 64);
        const uint64_t* a = acc.data() + kk / 64;
        for (int64_t x = 0; x < w; ++x) dst[x] = (a[x * words] & bit) != 0;
      }
    }
  }
  return out;
}

// Inflation costs over rows [r0, r1) x cols [c0, c1): each cell's squared distance in cells to the
// nearest lethal cell within `reach` cells (an integer, exact: the nearest lethal cell of each row
// within reach, then the best row), looked up in `table` (reach^2 + 1 costs, index 0 being a lethal
// cell's); cells with no lethal cell within reach cost 0. nav/costmap.py builds the table with the
// arithmetic it used on cv2.distanceTransform's exact distances, so the costs are the same.
py::array_t<uint8_t> inflate_costs(Array<bool> lethal_in, int64_t r0, int64_t c0, int64_t r1, int64_t c1,
                                   Array<uint8_t> table_in, int64_t reach) {
  if (lethal_in.ndim() != 2) throw std::invalid_argument("inflate_costs: lethal must be 2-D");
  const int64_t H = lethal_in.shape(0), W = lethal_in.shape(1);
  if (r0 < 0 || c0 < 0 || r1 > H || c1 > W || r0 > r1 || c0 > c1)
    throw std::invalid_argument("inflate_costs: window outside the grid");
  if (reach < 0 || table_in.ndim() != 1 || table_in.shape(0) != reach * reach + 1)
    throw std::invalid_argument("inflate_costs: the table must hold reach^2 + 1 costs");
  const int64_t h = r1 - r0, w = c1 - c0;
  py::array_t<uint8_t> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(h), static_cast<py::ssize_t>(w)});
  uint8_t* o = out.mutable_data();
  const bool* L = lethal_in.data();
  const uint8_t* table = table_in.data();
  {
    py::gil_scoped_release release;
    const int32_t far = static_cast<int32_t>(reach) + 1;  // "no lethal cell within reach along the row"
    const int64_t R0 = std::max<int64_t>(0, r0 - reach), R1 = std::min<int64_t>(H, r1 + reach);
    // g2[(y - R0) * w + x - c0]: squared columns to the nearest lethal cell of row y (far^2: none within reach)
    std::vector<int32_t> g2(static_cast<size_t>((R1 - R0) * w));
    const int64_t lo = std::max<int64_t>(0, c0 - reach), hi = std::min<int64_t>(W, c1 + reach);
    std::vector<int32_t> line(static_cast<size_t>(hi - lo));
    for (int64_t y = R0; y < R1; ++y) {
      const bool* row = L + y * W;
      int32_t d = far;
      for (int64_t x = lo; x < hi; ++x) {
        d = row[x] ? 0 : std::min(far, d + 1);
        line[x - lo] = d;
      }
      d = far;
      for (int64_t x = hi - 1; x >= lo; --x) {
        d = row[x] ? 0 : std::min(far, d + 1);
        line[x - lo] = std::min(line[x - lo], d);
      }
      int32_t* dst = g2.data() + (y - R0) * w;
      for (int64_t x = c0; x < c1; ++x) dst[x - c0] = line[x - lo] * line[x - lo];
    }
    // each cell's best row, min over rows yy of g2[yy] + (y - yy)^2: per column, the lower envelope of
    // those parabolas (Felzenszwalb and Huttenlocher's exact transform; rows with no lethal cell within
    // reach hold far^2, whose parabolas only matter beyond reach, where every cell costs 0)
    const int32_t limit = static_cast<int32_t>(reach * reach);
    const int64_t n = R1 - R0;
    std::vector<int64_t> v(static_cast<size_t>(n));        // rows of the envelope's parabolas
    std::vector<double> z(static_cast<size_t>(n) + 1);     // where each takes over
    std::vector<int32_t> col(static_cast<size_t>(n));
    const int32_t none = far * far;
    for (int64_t x = 0; x < w; ++x) {
      for (int64_t i = 0; i < n; ++i) col[i] = g2[i * w + x];
      int64_t k = -1;
      for (int64_t q = 0; q < n; ++q) {
        if (col[q] >= none) continue;
        const double fq = static_cast<double>(col[q]) + static_cast<double>(q * q);
        double sq = 0.0;
        while (k >= 0) {
          const int64_t p = v[k];
          sq = (fq - (static_cast<double>(col[p]) + static_cast<double>(p * p))) / static_cast<double>(2 * (q - p));
          if (sq > z[k]) break;
          --k;
        }
        ++k;
        v[k] = q;
        z[k] = k == 0 ? -std::numeric_limits<double>::infinity() : sq;
        z[k + 1] = std::numeric_limits<double>::infinity();
      }
      int64_t j = 0;
      for (int64_t y = r0; y < r1; ++y) {
        const int64_t q = y - R0;
        int32_t best = limit + 1;
        if (k >= 0) {
          while (z[j + 1] < static_cast<double>(q)) ++j;
          const int64_t p = v[j];
          best = col[p] + static_cast<int32_t>((q - p) * (q - p));
        }
        o[(y - r0) * w + x] = best <= limit ? table[best] : 0;
      }
    }
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_nav_core, m) {
  m.doc() = "DWA trajectory scoring, the footprint stack, the inflation and the map fusion rule (offload_nav's navigation)";
  py::detail::npy_api::get();  // numpy's C API at import, not lazily from a thread (see slam_core)
  m.def("dwa_score", &dwa_score, py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("v"), py::arg("w"),
        py::arg("times"), py::arg("steps"), py::arg("forward_point_distance"), py::arg("score_front"),
        py::arg("cost"), py::arg("cost_origin_x"), py::arg("cost_origin_y"), py::arg("cost_resolution"),
        py::arg("unknown_cost"), py::arg("mode"), py::arg("stack"), py::arg("stack_row0"),
        py::arg("stack_col0"), py::arg("potential"), py::arg("path_distance"), py::arg("path_far"),
        py::arg("plan_origin_x"),
        py::arg("plan_origin_y"), py::arg("plan_resolution"), py::arg("critics") = py::none(),
        "Rolls out constant-velocity arcs (N samples v, w at `times`) from (x, y, yaw) and scores them: "
        "returns (collides, occ, path_end, goal_end, path_front, goal_front, scored), arrays of N (occ to "
        "goal_front NaN for a colliding sample, whose scoring stops at the collision). collides: over "
        "all times, mode 0 by the footprint stack (bins, h, w) whose cell (0, 0) is costmap cell "
        "(stack_row0, stack_col0), mode 1 by the centre's cost >= 253; occ: highest cost over the first "
        "`steps` poses; the plan terms at the end pose (index steps - 1) and the point "
        "forward_point_distance ahead of it (= the end's when score_front is false); path_far: the path "
        "distance of points outside the plan's grid (its largest). critics: None rolls every sample "
        "out (scored all true); dwa_critics' weights (path_distance_bias, goal_distance_bias, "
        "occdist_scale, twirling_scale, speed_bias, max_vel_x, max_vel_trans, min_vel_trans, "
        "min_vel_theta) roll out only the samples that can still beat the best (bounded by their cost "
        "with occ = 0): the others have scored false, collides false and occ NaN (invalid in "
        "dwa_critics), and dwa_critics then chooses the sample it chooses without the bound.");
  m.def("dwa_samples", &dwa_samples, py::arg("lo_v"), py::arg("hi_v"), py::arg("lo_w"), py::arg("hi_w"),
        py::arg("nv"), py::arg("nw"),
        "(N, 2) samples (v, w) of the window [lo_v, hi_v] x [lo_w, hi_w]: nv x nw evenly spaced (plus w = 0 "
        "when the window holds it), v major.");
  m.def("dwa_critics", &dwa_critics, py::arg("v"), py::arg("w"), py::arg("collides"), py::arg("occ"),
        py::arg("path_end"), py::arg("goal_end"), py::arg("path_front"), py::arg("goal_front"),
        py::arg("path_distance_bias"), py::arg("goal_distance_bias"), py::arg("occdist_scale"),
        py::arg("twirling_scale"), py::arg("speed_bias"), py::arg("max_vel_x"), py::arg("max_vel_trans"),
        py::arg("min_vel_trans"), py::arg("min_vel_theta"),
        "The critics' sum per sample: (costs (inf where invalid), valid, best (-1: none), path, goal, occ, "
        "extra) with dwa_local_planner's weights (see nav/dwa.py).");
  m.def("fuse_block", &fuse_block, py::arg("out"), py::arg("row0"), py::arg("col0"), py::arg("cloud"),
        "In place: out[row0:row0+h, col0:col0+w] takes cloud's value where cloud is known and the robot's "
        "is not, or cloud's is farther from 50 (the map fusion's rule).");
  m.def("footprint_stack", &footprint_stack, py::arg("lethal"), py::arg("row0"), py::arg("col0"), py::arg("row1"),
        py::arg("col1"), py::arg("kernels"), py::arg("bins"),
        "bool (bins, row1 - row0, col1 - col0): whether a lethal cell of `lethal` (H, W) lies under the kernel "
        "of each heading bin centred on each window cell (cv2.dilate with the kernel, anchor at its centre). "
        "kernels: uint8 (bins, 2R+1, 2R+1), or the first bins / 2 of an even count (bin k >= bins / 2 is "
        "then bin k - bins / 2's).");
  m.def("inflate_costs", &inflate_costs, py::arg("lethal"), py::arg("row0"), py::arg("col0"), py::arg("row1"),
        py::arg("col1"), py::arg("table"), py::arg("reach"),
        "uint8 (row1 - row0, col1 - col0): table[d2] for each window cell, d2 its squared distance in cells to "
        "the nearest lethal cell of `lethal` (H, W) when that is within `reach` cells (table has reach^2 + 1 "
        "entries; 0 is a lethal cell's), else 0.");
}
