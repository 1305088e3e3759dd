// offload_nav._sim_core: a 2D ray caster against line segments, for the simulated planar lidar.
//
// The lidar's beams are horizontal, so all they can hit is the world's cross-section at the lidar's
// height: a set of segments (sim/lidar.py slices pybullet's own world mesh). A uniform grid of buckets
// and a 2D DDA walk per beam replace pybullet's 3D BVH query (0.9 ms per 720-beam scan, most of it
// Python-side marshalling of the hit tuples).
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

namespace {

template <typename T>
using Array = py::array_t<T, py::array::c_style | py::array::forcecast>;

class SegmentCaster {
 public:
  SegmentCaster(Array<double> segments, double cell) : cell_(cell) {
    if (segments.ndim() != 2 || segments.shape(1) != 4)
      throw std::invalid_argument("SegmentCaster: segments must be an (M, 4) array of x0, y0, x1, y1");
    if (!(cell > 0.0) || !std::isfinite(cell)) throw std::invalid_argument("SegmentCaster: cell must be > 0");
    const int64_t m = segments.shape(0);
    const double* s = segments.data();
    seg_.assign(s, s + 4 * m);
    for (double v : seg_)
      if (!std::isfinite(v)) throw std::invalid_argument("SegmentCaster: segment coordinates must be finite");
    if (m == 0) return;
    x0_ = y0_ = std::numeric_limits<double>::infinity();
    double x1 = -x0_, y1 = -y0_;
    for (int64_t i = 0; i < m; ++i) {
      x0_ = std::min({x0_, s[4 * i], s[4 * i + 2]}), x1 = std::max({x1, s[4 * i], s[4 * i + 2]});
      y0_ = std::min({y0_, s[4 * i + 1], s[4 * i + 3]}), y1 = std::max({y1, s[4 * i + 1], s[4 * i + 3]});
    }
    x0_ -= cell_, y0_ -= cell_;  // a margin so no segment lies on the grid's border
    nx_ = static_cast<int64_t>(std::ceil((x1 + cell_ - x0_) / cell_));
    ny_ = static_cast<int64_t>(std::ceil((y1 + cell_ - y0_) / cell_));
    if (nx_ * ny_ > 50'000'000) throw std::invalid_argument("SegmentCaster: the world is too large for this cell");
    buckets_.assign(nx_ * ny_, {});
    for (int64_t i = 0; i < m; ++i) {  // conservative: every cell of the segment's bounding box
      const double* p = &s[4 * i];
      const int64_t c0 = col(std::min(p[0], p[2])), c1 = col(std::max(p[0], p[2]));
      const int64_t r0 = row(std::min(p[1], p[3])), r1 = row(std::max(p[1], p[3]));
      for (int64_t r = r0; r <= r1; ++r)
        for (int64_t c = c0; c <= c1; ++c) buckets_[r * nx_ + c].push_back(static_cast<int32_t>(i));
    }
  }

  int64_t size() const { return static_cast<int64_t>(seg_.size() / 4); }

  // Distance along each beam (angles in the world frame) to the first segment within range_max, else inf.
  py::array_t<double> cast(double x, double y, Array<double> angles, double range_max) const {
    if (angles.ndim() != 1) throw std::invalid_argument("SegmentCaster.cast: angles must be 1-D");
    if (!std::isfinite(x) || !std::isfinite(y)) throw std::invalid_argument("SegmentCaster.cast: origin must be finite");
    const int64_t n = angles.shape(0);
    py::array_t<double> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(n)});
    double* d = out.mutable_data();
    const double* a = angles.data();
    {
      py::gil_scoped_release release;
      std::vector<int64_t> seen(seg_.size() / 4, -1);  // mailbox: a segment is tested once per beam
      for (int64_t k = 0; k < n; ++k) d[k] = beam(x, y, std::cos(a[k]), std::sin(a[k]), range_max, k, seen);
    }
    return out;
  }

 private:
  int64_t col(double x) const { return std::min(std::max<int64_t>(static_cast<int64_t>((x - x0_) / cell_), 0), nx_ - 1); }
  int64_t row(double y) const { return std::min(std::max<int64_t>(static_cast<int64_t>((y - y0_) / cell_), 0), ny_ - 1); }

  // ray (x, y) + t (dx, dy), |d| = 1, against segment i: t, or inf
  double hit(double x, double y, double dx, double dy, int64_t i) const {
    const double* p = &seg_[4 * i];
    const double ex = p[2] - p[0], ey = p[3] - p[1];
    const double den = dx * ey - dy * ex;
    if (std::fabs(den) < 1e-15) return std::numeric_limits<double>::infinity();  // parallel
    const double wx = p[0] - x, wy = p[1] - y;
    const double t = (wx * ey - wy * ex) / den;
    const double u = (wx * dy - wy * dx) / den;
    if (t < 0.0 || u < 0.0 || u > 1.0) return std::numeric_limits<double>::infinity();
    return t;
  }

  double beam(double x, double y, double dx, double dy, double range_max, int64_t stamp,
              std::vector<int64_t>& seen) const {
    const double inf = std::numeric_limits<double>::infinity();
    if (nx_ == 0) return inf;
    // clip the beam to the grid's box (slab test), then walk its cells in order (Amanatides & Woo)
    const double gx1 = x0_ + nx_ * cell_, gy1 = y0_ + ny_ * cell_;
    double t0 = 0.0, t1 = range_max;
    for (int axis = 0; axis < 2; ++axis) {
      const double o = axis == 0 ? x : y, dir = axis == 0 ? dx : dy;
      const double lo = axis == 0 ? x0_ : y0_, hi = axis == 0 ? gx1 : gy1;
      if (std::fabs(dir) < 1e-15) {
        if (o < lo || o > hi) return inf;
        continue;
      }
      double ta = (lo - o) / dir, tb = (hi - o) / dir;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta), t1 = std::min(t1, tb);
    }
    if (t0 > t1) return inf;
    const double sx = x + t0 * dx, sy = y + t0 * dy;
    int64_t c = col(sx), r = row(sy);
    const int64_t step_c = dx > 0 ? 1 : -1, step_r = dy > 0 ? 1 : -1;
    const double next_x = x0_ + (c + (dx > 0 ? 1 : 0)) * cell_;
    const double next_y = y0_ + (r + (dy > 0 ? 1 : 0)) * cell_;
    double tmax_c = std::fabs(dx) < 1e-15 ? inf : (next_x - x) / dx;
    double tmax_r = std::fabs(dy) < 1e-15 ? inf : (next_y - y) / dy;
    const double tdelta_c = std::fabs(dx) < 1e-15 ? inf : cell_ / std::fabs(dx);
    const double tdelta_r = std::fabs(dy) < 1e-15 ? inf : cell_ / std::fabs(dy);
    double best = inf;
    while (true) {
      for (int32_t i : buckets_[r * nx_ + c]) {
        if (seen[i] == stamp) continue;
        seen[i] = stamp;
        best = std::min(best, hit(x, y, dx, dy, i));
      }
      const double cell_exit = std::min(tmax_c, tmax_r);
      if (best <= cell_exit || cell_exit > t1) break;  // nothing nearer can lie in a later cell
      if (tmax_c < tmax_r) {
        c += step_c, tmax_c += tdelta_c;
        if (c < 0 || c >= nx_) break;
      } else {
        r += step_r, tmax_r += tdelta_r;
        if (r < 0 || r >= ny_) break;
      }
    }
    return best <= range_max ? best : inf;
  }

  double cell_;
  std::vector<double> seg_;
  double x0_ = 0.0, y0_ = 0.0;
  int64_t nx_ = 0, ny_ = 0;
  std::vector<std::vector<int32_t>> buckets_;
};

// A lidar's readings from the true distances (REP 117), as sim/lidar.py's PlanarLidar.cast describes
// them: the same float64 arithmetic per beam as its numpy steps, one pass instead of eight arrays.
py::array_t<float> lidar_readings(Array<double> true_in, py::object noise_in, py::object draw_in,
                                  double dropout_prob, double range_min, double range_max) {
  if (true_in.ndim() != 1) throw std::invalid_argument("lidar_readings: distances must be 1-D");
  const int64_t n = true_in.shape(0);
  auto optional = [n](py::object o, const char* what) -> Array<double> {
    if (o.is_none()) return Array<double>();
    Array<double> a = Array<double>::ensure(o);
    if (!a || a.ndim() != 1 || a.shape(0) != n)
      throw std::invalid_argument(std::string("lidar_readings: ") + what + " must be 1-D, one per beam");
    return a;
  };
  const Array<double> noise = optional(noise_in, "noise"), draw = optional(draw_in, "draw");
  const double* t = true_in.data();
  const double* nz = noise_in.is_none() ? nullptr : noise.data();
  const double* dr = draw_in.is_none() ? nullptr : draw.data();
  py::array_t<float> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(n)});
  float* o = out.mutable_data();
  const double inf = std::numeric_limits<double>::infinity();
  for (int64_t k = 0; k < n; ++k) {
    bool hit = t[k] < range_max;
    double r = hit ? t[k] : range_max;
    if (nz) r = r + (hit ? 1.0 : 0.0) * nz[k];  // numpy's ranges + hit * noise
    if (dr) hit = hit && dr[k] >= dropout_prob;
    double v = hit ? r : inf;
    if (hit && r >= range_max) v = inf;
    if (hit && r < range_min) v = -inf;
    o[k] = static_cast<float>(v);
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_sim_core, m) {
  m.doc() = "2D ray casting against line segments (offload_nav's planar lidar)";
  py::detail::npy_api::get();  // numpy's C API at import, not lazily from a thread (see slam_core)
  py::class_<SegmentCaster>(m, "SegmentCaster")
      .def(py::init<Array<double>, double>(), py::arg("segments"), py::arg("cell") = 0.5,
           "Casts beams against segments (M, 4) x0, y0, x1, y1, bucketed on a grid of `cell` m.")
      .def_property_readonly("size", &SegmentCaster::size, "Number of segments")
      .def("cast", &SegmentCaster::cast, py::arg("x"), py::arg("y"), py::arg("angles"), py::arg("range_max"),
           "Distance (float64, one per angle) from (x, y) along each world-frame angle to the first "
           "segment within range_max; inf where there is none.");
  m.def("lidar_readings", &lidar_readings, py::arg("distances"), py::arg("noise"), py::arg("draw"),
        py::arg("dropout_prob"), py::arg("range_min"), py::arg("range_max"),
        "Readings (float32) from true distances: misses and returns at or beyond range_max +inf, returns "
        "below range_min -inf; `noise` (or None) added to returns, a return whose `draw` (or None) is "
        "below dropout_prob dropped (+inf).");
}
