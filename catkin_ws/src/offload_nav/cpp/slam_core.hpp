// offload_nav._slam_core: the GridSlam class (the scan-to-map / particle-filter and pose-graph back-ends
// behind one interface). Its parts live in files by job:
//   slam_core.cpp       construction, the back-ends' options (the ini's keys), scan processing
//   particle_slam.cpp   icp and rbpf: scan-to-map matching against keyframes, one or many particles
//   graph_slam.cpp      graph: keyframes in an MRPT pose graph with loop closures
//   keyframe.cpp        what both back-ends share: their common options, keyframes and their rendering
//   scan_geometry.cpp   hits, scanner-derived distances, a scan's points, rendering a scan into a grid
//   pl_icp.cpp          point-to-line ICP;  correlative.cpp  the loop-closure search
//   grid_export.cpp     the grid's export (occupancy probabilities) and entropy
//   bindings.cpp        the Python module
//
// The same object serves the ROS node and the in-process RL training environment, so it is built for
// many cheap process() calls, fast numpy export of the grid and resets that free everything.
//
// Back-ends, chosen at construction by method (the same scan geometry rules in all of them):
//   "icp"   ParticleSlam with one particle and no proposal noise: scan-to-map point-to-line ICP against
//           the recent keyframes and the old ones near the pose (particle_slam.hpp); fast
//   "rbpf"  ParticleSlam with many particles: gmapping's Rao-Blackwellised particle filter
//   "graph" PoseGraphSlam: keyframes in an MRPT pose graph with loop closures (graph_slam.hpp)
// Options come from an .ini file (config/slam_<method>.ini), read once with MRPT's config parser; a key
// the ini leaves out keeps its option struct's default, and the defaults are the shipped inis' values
// ("icp": ParticleSlamOptions::scan_matching(), slam_icp.ini; test_slam_core.py holds them together).
#pragma once

#include <mrpt/version.h>

#include "graph_slam.hpp"
#include "particle_slam.hpp"

#include <mrpt/config/CConfigFileMemory.h>
#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/obs/CObservation2DRangeScan.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/poses/CPose3D.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#if MRPT_VERSION < 0x250
#error "offload_nav._slam_core needs MRPT >= 2.5 (Debian 12 ships 2.5.8, Debian 13 ships 2.14)"
#endif

using mrpt::maps::COccupancyGridMap2D;
using mrpt::obs::CObservation2DRangeScan;
using mrpt::poses::CPose2D;
using mrpt::poses::CPose3D;

namespace slam_core_detail
{
constexpr double kTwoPi = 6.283185307179586;

// Occupancy probability (not MRPT's "freeness") for every possible 8-bit cell value. MRPT cells hold
// log-odds of being FREE: l2p(cell) is p(free), so occupancy is 1 - l2p; cell == 0 is exactly 0.5.
template <typename cell_t>
inline float occupancy_of(cell_t c)
{
	return 1.0f - COccupancyGridMap2D::l2p(c);
}

struct OccLut
{
	std::array<float, 256> p{};
	OccLut()
	{
		for (int v = -128; v < 128; ++v)
			p[static_cast<uint8_t>(static_cast<int8_t>(v))] =
				occupancy_of(static_cast<COccupancyGridMap2D::cellType>(v));
	}
};


}  // namespace slam_core_detail
using namespace slam_core_detail;

struct SlamCoreOptions
{
	std::string method = "icp";
	std::string ini_path;
	std::string section = "MappingApplication";
	double resolution = 0;	// <= 0: keep the ini value
	double map_size = 0;  // <= 0: 20 m; else initial square extent (m), grows anyway
	int particles = 0;	// <= 0: keep the ini's particles (rbpf only)
	double keyframe_distance = -1;	 // < 0: keep the ini's; else in place of it (0 = derived)
	double keyframe_angle_deg = -1;	 // < 0: keep the ini's
	offload_nav::LaserMount laser;	// the laser's pose on the base
	double laser_z = 0;				// its height: checked, not used (the back-ends are planar)
	long seed = 0;	// seed of the rbpf's proposal noise, reapplied on every reset (< 0: 0)
	// true: the map frame is the odometry frame (the first scan's pose is its odometry pose), so SLAM
	// instances started at different times share one frame; false: the first pose is the origin.
	bool origin_at_odom = true;
};

class GridSlam
{
   public:
	explicit GridSlam(SlamCoreOptions o);

	void reset();

	// Returns true if this scan was inserted in the map (a keyframe).
	bool process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
				 double range_max, double ox, double oy, double oyaw, double stamp);

	// Every processed scan's stamp and base pose: the graph back-end's at its optimised keyframes,
	// the others' as estimated online.
	std::vector<std::array<double, 4>> trajectory() const;

	size_t n_loop_edges() const { return graph_ ? graph_->n_loop_edges() : 0; }

	std::array<double, 3> pose() const;


   public:
	struct GridSnapshot
	{
		std::vector<float> prob;
		std::vector<uint8_t> known;
		float resolution = 0, x_min = 0, y_min = 0;
		unsigned width = 0, height = 0;
	};

	// Copies the current best grid (row-major, rows = y from y_min, cols = x from x_min).
	GridSnapshot snapshot(bool with_data) const;

	// The grid as nav_msgs/OccupancyGrid data: round(100 p) per cell (p as float32), -1 unknown; the
	// geometry in `geometry` (its prob/known left empty). One table lookup per cell.
	std::vector<int8_t> percent(GridSnapshot& geometry) const;

	struct Entropy
	{
		double H = 0, I = 0, mean_H = 0, mean_I = 0, mapped_area = 0;
		size_t mapped_cells = 0, cells = 0;
	};

	// Grid entropy in bits: a cell with occupancy p contributes h(p) = -p log2 p - (1-p) log2 (1-p)
	// (1 bit when unknown). Not COccupancyGridMap2D::computeEntropy(): in MRPT 2.5 its table forces
	// h = 0 for cell value 0, which is the *unknown* log-odds cell, so an empty grid reports H = 0 and
	// every cell "mapped".
	Entropy entropy() const;

	const SlamCoreOptions& options() const { return opts_; }
	// Every ini key a method reads, with its default (what a key absent from the ini gets): "icp" has
	// ParticleSlamOptions::scan_matching()'s, "rbpf" ParticleSlamOptions', "graph" GraphSlamOptions'.
	using OptionDefaults = std::vector<std::pair<std::string, std::variant<int, double>>>;
	static OptionDefaults default_options(const std::string& method);
	double last_update_ms() const { return last_update_ms_; }
	size_t n_updates() const { return n_updates_; }
	size_t n_keyframes() const { return n_keyframes_; }
	bool last_inserted() const { return last_inserted_; }
	bool last_degenerate() const { return last_degenerate_; }
	std::string method() const { return opts_.method; }

   private:
	// The back-end's options: the keys of the ini section over the defaults of its option struct, then
	// the construction overrides.
	template <class Options>
	Options read_options(Options o) const;

	// x0: the initial pose (nullptr: the origin).
	void build(const CPose2D* x0 = nullptr);

	const COccupancyGridMap2D& best_grid() const;

	SlamCoreOptions opts_;
	mrpt::config::CConfigFileMemory cfg_;
	std::unique_ptr<offload_nav::PoseGraphSlam> graph_;
	std::unique_ptr<offload_nav::ParticleSlam> particle_;
	mutable std::mutex mtx_;

	CPose2D prev_odo_;
	bool have_prev_odo_ = false;
	size_t n_updates_ = 0, n_keyframes_ = 0;
	double last_update_ms_ = 0;
	bool last_inserted_ = false;
	bool last_degenerate_ = false;
};
