// offload_nav._slam_core: the Python module (pybind11) over GridSlam.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <nanoflann.hpp>

#include "kd_tree.hpp"
#include "slam_core.hpp"

namespace py = pybind11;

namespace
{
void check_finite(double v, const char* name)
{
	if (!std::isfinite(v)) throw py::value_error(std::string(name) + " must be finite, got " + std::to_string(v));
}

// Hands a buffer to numpy without a copy; the capsule frees it with the array. Out is the numpy
// element type (bool is filled from 0/1 bytes). Only array_t with explicit strides is used: pybind11
// 2.10 predates NumPy 2, whose dtype struct layout changed, and this path never reads descr->elsize.
template <typename Out, typename T>
py::array_t<Out> to_numpy_2d(std::vector<T>&& v, size_t h, size_t w)
{
	static_assert(sizeof(Out) == sizeof(T), "element size mismatch");
	auto* heap = new std::vector<T>(std::move(v));
	py::capsule owner(heap, [](void* p) { delete static_cast<std::vector<T>*>(p); });
	return py::array_t<Out>(
		{static_cast<py::ssize_t>(h), static_cast<py::ssize_t>(w)},
		{static_cast<py::ssize_t>(w * sizeof(T)), static_cast<py::ssize_t>(sizeof(T))},
		reinterpret_cast<const Out*>(heap->data()), owner);
}

py::dict grid_dict(const GridSlam& s)
{
	GridSlam::GridSnapshot snap;
	{
		py::gil_scoped_release nogil;
		snap = s.snapshot(true);
	}
	py::dict d;
	d["probability"] = to_numpy_2d<float>(std::move(snap.prob), snap.height, snap.width);
	d["known"] = to_numpy_2d<bool>(std::move(snap.known), snap.height, snap.width);
	d["resolution"] = snap.resolution;
	d["x_min"] = snap.x_min;
	d["y_min"] = snap.y_min;
	d["width"] = snap.width;
	d["height"] = snap.height;
	return d;
}

// nanoflann's view of the points.
struct KdSource
{
	const std::vector<offload_nav::KdTree2::Point>* xy;
	size_t kdtree_get_point_count() const { return xy->size(); }
	float kdtree_get_pt(size_t i, int dim) const { return (*xy)[i][dim]; }
	template <class BBox>
	bool kdtree_get_bbox(BBox&) const
	{
		return false;
	}
};

// The result set NormalCloud::nearest used with nanoflann.
struct KdBounded
{
	using DistanceType = float;	 // (nanoflann >= 1.5 asks for it, and for sort())
	float worst;
	size_t index = 0;
	bool found = false;
	bool full() const { return found; }
	float worstDist() const { return worst; }
	bool addPoint(float dist, unsigned long i)
	{
		if (dist < worst) worst = dist, index = i, found = true;
		return true;
	}
	void sort() {}	// one point
};

// The nearest point within max_d2 of each query: by offload_nav::KdTree2 (what the SLAM uses), or by
// nanoflann's own tree and search (reference: the tree MRPT's kdTreeClosestPoint2D builds, leaves
// of 10, searched with max_d2 as the initial worst distance), for the tests to compare the two.
py::tuple kd_nearest(py::array_t<float, py::array::c_style | py::array::forcecast> points,
					 py::array_t<float, py::array::c_style | py::array::forcecast> queries, float max_d2, bool reference)
{
	if (points.ndim() != 2 || points.shape(1) != 2 || queries.ndim() != 2 || queries.shape(1) != 2)
		throw py::value_error("kd_nearest: points and queries must be (N, 2) arrays");
	using Point = offload_nav::KdTree2::Point;
	std::vector<Point> pts(static_cast<size_t>(points.shape(0)));
	for (size_t i = 0; i < pts.size(); ++i) pts[i] = {points.at(i, 0), points.at(i, 1)};
	const size_t m = static_cast<size_t>(queries.shape(0));
	std::vector<int64_t> index(m, -1);
	std::vector<float> d2(m, std::numeric_limits<float>::quiet_NaN());
	KdSource source{&pts};
	using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, KdSource, float, unsigned int>,
													 KdSource, 2, unsigned long>;
	std::unique_ptr<Tree> tree;
	offload_nav::KdTree2 ours;
	if (reference && !pts.empty())
		tree = std::make_unique<Tree>(2, source, nanoflann::KDTreeSingleIndexAdaptorParams(10));
	else
		ours.build(pts);
	for (size_t j = 0; j < m; ++j)
	{
		const float q[2] = {queries.at(j, 0), queries.at(j, 1)};
		if (reference)
		{
			if (!tree) continue;
			KdBounded r{max_d2};
			tree->findNeighbors(r, q, {});
			if (r.found) index[j] = static_cast<int64_t>(r.index), d2[j] = r.worst;
		}
		else
		{
			size_t i;
			float d;
			if (ours.nearest(q[0], q[1], max_d2, i, d)) index[j] = static_cast<int64_t>(i), d2[j] = d;
		}
	}
	// an explicit shape and strides: array_t(count, ptr) gave stride-0 arrays with this pybind11
	const std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(m)};
	return py::make_tuple(py::array_t<int64_t>(shape, {static_cast<py::ssize_t>(sizeof(int64_t))}, index.data()),
						  py::array_t<float>(shape, {static_cast<py::ssize_t>(sizeof(float))}, d2.data()));
}
}  // namespace

PYBIND11_MODULE(_slam_core, m)
{
	m.doc() =
		"2D grid SLAM over MRPT (scan-to-map ICP, a particle filter or a pose graph), for offload_nav.\n"
		"Use offload_nav.slam.grid_slam (the Python facade) rather than this module directly.";
	m.attr("MRPT_VERSION") = py::str(MRPT_version_str);
	// pybind11 < 2.12 looks numpy's C API up in a function-local static on first use, importing numpy
	// inside it: two threads whose first process() calls meet (cloud_slam's clients) deadlock on the
	// static's guard and the GIL. Done here, at import, it happens once under the import lock.
	py::detail::npy_api::get();
	m.def("kd_nearest", &kd_nearest, py::arg("points"), py::arg("queries"), py::arg("max_d2"),
		  py::arg("reference") = false,
		  "(index int64, d2 float32) of the nearest point within max_d2 of each query (-1, nan: none), by the "
		  "SLAM's KD-tree or (reference=True) by nanoflann's: for tests.");

	m.def(
		"default_options",
		[](const std::string& method) {
			py::dict d;
			for (const auto& [key, value] : GridSlam::default_options(method))
				d[py::str(key)] = std::visit([](auto v) { return py::cast(v); }, value);
			return d;
		},
		py::arg("method"),
		"{ini key: default} of every key method (\"icp\", \"rbpf\" or \"graph\") reads from its ini: what a "
		"key the ini leaves out gets. For the tests that tie config/slam_<method>.ini to these defaults.");

	py::class_<GridSlam>(m, "GridSlam", R"doc(
Grid SLAM (on MRPT's maps, ICP and pose-graph optimiser) fed with laser scans and wheel odometry.

Frames: with origin_at_odom (the default) the map frame starts equal to the odometry frame: the pose
of the FIRST scan after construction or reset() is its odometry pose, so instances started at
different times (robot and cloud SLAM) share one map frame. Otherwise that first pose is the origin.
pose is the base (not laser) pose in the map frame.
Odometry is used as the motion prior (every match starts from it; the RBPF samples around it).

Grid: occupancy probability (not MRPT's freeness), float32, row-major with rows along y from y_min and
columns along x from x_min (nav_msgs/OccupancyGrid order); unknown cells are exactly 0.5 and known is
False. The grid grows as the robot explores; exports give its current extent.
)doc")
		.def(
			py::init([](const std::string& method, const std::string& ini_path, const std::string& section,
						double resolution,
						double map_size, int particles, double laser_x, double laser_y, double laser_z,
						double laser_yaw, long seed, bool origin_at_odom, double keyframe_distance,
						double keyframe_angle_deg) {
				SlamCoreOptions o;
				o.method = method;
				o.ini_path = ini_path;
				o.section = section;
				o.resolution = resolution;
				o.map_size = map_size;
				o.particles = particles;
				o.laser = {laser_x, laser_y, laser_yaw};
				o.laser_z = laser_z;
				o.seed = seed;
				o.origin_at_odom = origin_at_odom;
				o.keyframe_distance = keyframe_distance;
				o.keyframe_angle_deg = keyframe_angle_deg;
				return std::make_unique<GridSlam>(std::move(o));
			}),
			py::arg("method"), py::arg("ini_path"), py::arg("section") = "MappingApplication",
			py::arg("resolution") = 0.0, py::arg("map_size") = 0.0, py::arg("particles") = 0,
			py::arg("laser_x") = 0.0, py::arg("laser_y") = 0.0, py::arg("laser_z") = 0.0,
			py::arg("laser_yaw") = 0.0, py::arg("seed") = 0, py::arg("origin_at_odom") = true,
			py::arg("keyframe_distance") = -1.0, py::arg("keyframe_angle_deg") = -1.0,
			R"doc(method: "icp", "rbpf" or "graph". ini_path: MRPT .ini (read once). section: builder/maps section;
resolution, map_size (m, initial square extent), particles (rbpf): overrides when > 0. laser_*: laser
pose in the base frame. seed: of the rbpf's proposal noise, reapplied on every reset().
origin_at_odom: see the class doc (frames). keyframe_distance (m), keyframe_angle_deg: in place of the
ini's when >= 0.)doc")
		.def(
			"process",
			[](GridSlam& s, py::array_t<float, py::array::c_style | py::array::forcecast> ranges,
			   double angle_min, double angle_increment, double range_min, double range_max, double odom_x,
			   double odom_y, double odom_yaw, double stamp_seconds, double angle_max) {
				if (ranges.ndim() != 1)
					throw py::value_error("ranges must be a 1-D array, got ndim=" + std::to_string(ranges.ndim()));
				const size_t n = static_cast<size_t>(ranges.shape(0));
				if (n < 2) throw py::value_error("ranges needs at least 2 beams, got " + std::to_string(n));
				check_finite(angle_min, "angle_min");
				check_finite(angle_increment, "angle_increment");
				if (angle_increment == 0) throw py::value_error("angle_increment must be non-zero");
				check_finite(range_min, "range_min");
				check_finite(range_max, "range_max");
				if (range_min < 0) throw py::value_error("range_min must be >= 0");
				if (!(range_max > range_min))
					throw py::value_error(
						"range_max (" + std::to_string(range_max) + ") must be > range_min (" +
						std::to_string(range_min) + ")");
				for (double v : {odom_x, odom_y, odom_yaw}) check_finite(v, "odometry");
				check_finite(stamp_seconds, "stamp_seconds");
				if (n * std::abs(angle_increment) > kTwoPi * (1 + 1e-4))
					throw py::value_error(
						"ranges length mismatch: " + std::to_string(n) + " beams x |angle_increment| " +
						std::to_string(std::abs(angle_increment)) + " rad exceeds a full turn");
				if (!std::isnan(angle_max))
				{
					check_finite(angle_max, "angle_max");
					const double expected = std::round((angle_max - angle_min) / angle_increment) + 1;
					if (expected != static_cast<double>(n))
						throw py::value_error(
							"ranges length mismatch: got " + std::to_string(n) +
							" beams, angle_min/angle_max/angle_increment imply " +
							std::to_string(static_cast<long>(expected)));
				}
				const float* data = ranges.data();
				py::gil_scoped_release nogil;  // ranges stays alive: the caster holds a reference
				return s.process(
					data, n, angle_min, angle_increment, range_min, range_max, odom_x, odom_y, odom_yaw,
					stamp_seconds);
			},
			py::arg("ranges"), py::arg("angle_min"), py::arg("angle_increment"), py::arg("range_min"),
			py::arg("range_max"), py::arg("odom_x"), py::arg("odom_y"), py::arg("odom_yaw"),
			py::arg("stamp_seconds"), py::arg("angle_max") = std::numeric_limits<double>::quiet_NaN(),
			R"doc(Feeds one scan (beam i at angle_min + i*angle_increment in the laser frame) and the
odometry pose (any fixed odom frame; only increments are used) at its time. A beam is a hit if finite
and in [range_min, range_max); +inf or >= range_max means no return within range_max and clears free
space up to range_max; NaN, -inf and < range_min are ignored. angle_max, if given, must agree with the
number of beams. Returns True when the scan became a map keyframe. Raises ValueError on bad input.)doc")
		.def(
			"reset",
			[](GridSlam& s) {
				py::gil_scoped_release nogil;
				s.reset();
			},
			"Forgets map, keyframes, particles and pose (all freed); the next scan starts a new map (frames: see the class doc).")
		.def_property_readonly(
			"pose",
			[](const GridSlam& s) {
				py::gil_scoped_release nogil;
				return s.pose();
			},
			"(x, y, yaw) of the robot base in the map frame.")
		.def("grid", &grid_dict,
			 "Snapshot dict: probability (float32 HxW), known (bool HxW), resolution, x_min, y_min, width, height.")
		.def(
			"occupancy",
			[](const GridSlam& s) {
				GridSlam::GridSnapshot snap;
				{
					py::gil_scoped_release nogil;
					snap = s.snapshot(true);
				}
				return to_numpy_2d<float>(std::move(snap.prob), snap.height, snap.width);
			},
			"Occupancy probability, float32 HxW (rows = y); unknown cells are exactly 0.5.")
		.def(
			"occupancy_percent",
			[](const GridSlam& s) {
				GridSlam::GridSnapshot geo;
				std::vector<int8_t> data;
				{
					py::gil_scoped_release nogil;
					data = s.percent(geo);
				}
				py::dict d;
				d["data"] = to_numpy_2d<int8_t>(std::move(data), geo.height, geo.width);
				d["resolution"] = geo.resolution;
				d["x_min"] = geo.x_min;
				d["y_min"] = geo.y_min;
				return d;
			},
			"The grid as OccupancyGrid data: dict of data (int8 HxW, rows = y: round(100 p), -1 unknown), "
			"resolution, x_min, y_min.")
		.def(
			"grid_geometry",
			[](const GridSlam& s) {
				GridSlam::GridSnapshot snap;
				{
					py::gil_scoped_release nogil;
					snap = s.snapshot(false);
				}
				return py::make_tuple(snap.resolution, snap.x_min, snap.y_min, snap.width, snap.height);
			},
			"(resolution, x_min, y_min, width, height) of the current grid.")
		.def(
			"entropy",
			[](const GridSlam& s) {
				GridSlam::Entropy e;
				{
					py::gil_scoped_release nogil;
					e = s.entropy();
				}
				py::dict d;
				d["H"] = e.H;
				d["I"] = e.I;
				d["mean_H"] = e.mean_H;
				d["mean_I"] = e.mean_I;
				d["mapped_cells"] = e.mapped_cells;
				d["mapped_area"] = e.mapped_area;
				d["cells"] = e.cells;
				return d;
			},
			"Entropy of the current grid in bits: H = sum of cell entropies (an unknown cell is 1 bit, so H "
			"grows with the grid extent), I = cells - H, mean_H, mean_I, mapped_cells (known cells), "
			"mapped_area (m^2), cells.")
		.def_property_readonly("last_update_ms", &GridSlam::last_update_ms,
							   "Wall time (ms) of the MRPT work in the last process() call.")
		.def_property_readonly("n_updates", &GridSlam::n_updates, "process() calls since the last reset.")
		.def_property_readonly("n_keyframes", &GridSlam::n_keyframes, "Scans inserted in the map since reset.")
		.def_property_readonly("last_inserted", &GridSlam::last_inserted,
							   "Whether the last process() call inserted its scan in the map.")
		.def_property_readonly("last_degenerate", &GridSlam::last_degenerate,
							   "Whether the last scan constrained some direction too weakly (min_constraint) "
							   "so that the odometry was kept along it.")
		.def(
			"trajectory",
			[](const GridSlam& s) {
				std::vector<std::array<double, 4>> t;
				{
					py::gil_scoped_release nogil;
					t = s.trajectory();
				}
				std::vector<double> flat;
				flat.reserve(4 * t.size());
				for (const auto& r : t) flat.insert(flat.end(), r.begin(), r.end());
				return to_numpy_2d<double>(std::move(flat), t.size(), 4);
			},
			"(N, 4) float64: stamp, x, y, yaw of the base for every scan since reset; the graph method's at "
			"its latest optimised keyframe poses, the others' as estimated when each scan came.")
		.def_property_readonly("n_loop_edges", &GridSlam::n_loop_edges,
							   "Loop-closure edges in the pose graph (graph method; 0 otherwise).")
		.def_property_readonly("method", &GridSlam::method);
}
