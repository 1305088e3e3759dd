// offload_nav._slam_core: the GridSlam class (MRPT ICP / RBPF builders and the graph back-end behind
// one interface). Its parts live in files by job:
//   slam_core.cpp       construction, the ICP / RBPF builders, scan processing, grid insertion
//   corridor_match.cpp  matching that holds a scan along directions it leaves free (corridors)
//   grid_export.cpp     the grid's export (occupancy probabilities) and entropy
//   bindings.cpp        the Python module
//
// The same object serves the ROS node and the in-process RL training environment, so it is built for
// many cheap process() calls, fast numpy export of the grid and resets that free everything.
//
// Two MRPT back-ends, chosen at construction:
//   "icp"  mrpt::slam::CMetricMapBuilderICP   (scan-to-map ICP starting from the odometry prior; fast)
//   "rbpf" mrpt::slam::CMetricMapBuilderRBPF  (Rao-Blackwellised PF; the shipped ini selects
//          PF_algorithm = pfOptimalProposal, i.e. gmapping-like ICP-refined proposals)
// Options come from an MRPT .ini file loaded the way MRPT's icp-slam / rbpf-slam apps load theirs.
//
// Who writes what:
//   * The MRPT builders own localisation and their point maps (ICP reference, RBPF proposals); they see a
//     scan in which only real hits are valid.
//   * The occupancy grids are written by this class, never by the builders (their
//     genericMapParams.enableObservationInsertion is forced off). Right after a builder inserts a keyframe,
//     the same scan is inserted into the grid(s) at the pose(s) the builder used, with two fixes:
//       1. "no return within range_max" beams (+inf or >= range_max) are made valid rays of length
//          range_max, with the grid's maxDistanceInsertion lowered to min(ini value, range_max) for that
//          insertion: MRPT then clears free space up to range_max and, since the ray is not shorter than
//          maxDistanceInsertion, marks no occupied end cell. (MRPT's own considerInvalidRangesAsFreeSpace
//          only clears an invalid ray up to half of the previous valid range, which is not what a clipped
//          ray means; it is forced off, so NaN / -inf / < range_min beams are not free space at all.)
//       2. exact beam angles: COccupancyGridMap2D's ray caster steps aperture/N between beams while MRPT's
//          point clouds step aperture/(N-1). The builder's scan uses aperture=(N-1)*inc (points exact),
//          the grid's scan uses aperture=N*inc with the sensor yaw shifted accordingly (rays exact), so
//          beam i is at angle_min + i*angle_increment in both; otherwise grid rays drift by up to one beam
//          (0.5 deg: 10 cm at 12 m) across a 360-degree scan.
#pragma once

#include <mrpt/version.h>

#include "graph_slam.hpp"

#include <mrpt/bayes/CParticleFilter.h>
#include <mrpt/config/CConfigFileMemory.h>
#include <mrpt/maps/CMultiMetricMap.h>
#include <mrpt/maps/CMultiMetricMapPDF.h>
#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/maps/CSimpleMap.h>
#include <mrpt/maps/CSimplePointsMap.h>
#include <mrpt/obs/CActionCollection.h>
#include <mrpt/obs/CActionRobotMovement2D.h>
#include <mrpt/obs/CObservation2DRangeScan.h>
#include <mrpt/obs/CSensoryFrame.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/poses/CPose3D.h>
#include <mrpt/poses/CPose3DPDF.h>
#include <mrpt/poses/CPose3DPDFParticles.h>
#include <mrpt/poses/CPosePDFGaussian.h>
#include <mrpt/random/RandomGenerators.h>
#include <mrpt/slam/CICP.h>
#include <mrpt/slam/CMetricMapBuilderICP.h>
#include <mrpt/slam/CMetricMapBuilderRBPF.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#if MRPT_VERSION < 0x250
#error "offload_nav._slam_core needs MRPT >= 2.5 (Debian 12 ships 2.5.8, Debian 13 ships 2.14)"
#endif

using mrpt::maps::CMultiMetricMap;
using mrpt::maps::COccupancyGridMap2D;
using mrpt::maps::TSetOfMetricMapInitializers;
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


// All occupancy grids in a multi-metric map (normally exactly one).
inline std::vector<COccupancyGridMap2D::Ptr> grids_of(const CMultiMetricMap& mm)
{
	std::vector<COccupancyGridMap2D::Ptr> out;
	for (size_t i = 0;; ++i)
	{
		auto g = mm.mapByClass<COccupancyGridMap2D>(i);
		if (!g) break;
		out.push_back(g);
	}
	return out;
}
}  // namespace slam_core_detail
using namespace slam_core_detail;

struct SlamCoreOptions
{
	std::string method = "icp";
	std::string ini_path;
	std::string section = "MappingApplication";
	std::string icp_section = "ICP";
	std::string motion_section = "MotionModel";
	double resolution = 0;	// <= 0: keep the ini value
	double map_size = 0;  // <= 0: keep the ini extent; else initial square extent (m), grows anyway
	int particles = 0;	// <= 0: keep the ini sampleSize (rbpf only)
	double laser_x = 0, laser_y = 0, laser_z = 0, laser_yaw = 0;
	long seed = 0;	// < 0: do not reseed MRPT's global RNG (rbpf sampling)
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

   private:
	bool finish_update(bool inserted, std::chrono::steady_clock::time_point t0, double stamp);

	std::array<double, 3> current_pose() const;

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
	double last_update_ms() const { return last_update_ms_; }
	size_t n_updates() const { return n_updates_; }
	size_t n_keyframes() const { return n_keyframes_; }
	bool last_inserted() const { return last_inserted_; }
	bool last_degenerate() const { return last_degenerate_; }
	std::string method() const { return opts_.method; }

   private:
	static bool is_no_return(float r, float rmax) { return offload_nav::is_no_return(r, rmax); }

	static CPose2D to_pose2d(const std::array<double, 3>& p) { return CPose2D(p[0], p[1], p[2]); }

	// Laser pose on the robot with its x axis rotated by yaw_in_laser (MRPT scans are symmetric about
	// the sensor's x axis, so the scan centre goes into the sensor yaw).
	CPose3D laser_pose3d(double yaw_in_laser) const
	{
		return CPose3D(opts_.laser_x, opts_.laser_y, opts_.laser_z, opts_.laser_yaw + yaw_in_laser, 0, 0);
	}

	// Clears match[i] for hits that, seen from the robot pose `robot`, have no occupied cell of the
	// current best grid within overlap_radius_.
	void overlap_filter(const CPose2D& robot, const float* ranges, size_t n, double angle_min,
						double angle_inc, std::vector<uint8_t>& match) const;

	// Weakest translational direction (unit (vx, vy), laser frame) of the matched hits, and how much
	// they constrain it: lambda_min of sum(n n^T) over their local line normals, i.e. roughly "how many
	// points" face that direction. Normals come from a line fit over +-4 neighbouring beams.
	struct Normals
	{
		std::vector<double> px, py, nx, ny;	 // hit points and their unit normals, laser frame
		std::vector<uint8_t> ok;  // normal available (point on a locally straight surface)
	};

	static void weakest_direction(const float* ranges, const std::vector<uint8_t>& hit,
								  const std::vector<uint8_t>& match, size_t n, double angle_min,
								  double angle_inc, double& lambda_min, double& vx, double& vy, Normals& out);

	// Point-to-line alignment of the matched hits to the occupied cells of the best grid, solving only
	// for the heading and the translation across (ux, uy) (robot frame); the translation along the
	// weak direction stays at the prior. Point-to-line residuals cost nothing for sliding along a
	// wall, so unlike point-to-point ICP they are not biased by how the scan samples the walls.
	// Returns the correction prior^-1 (+) result (robot frame), identity if too few points match.
	CPose2D constrained_match(const CPose2D& prior, double ux, double uy, const Normals& nm,
							  const std::vector<uint8_t>& match) const;

	void load_motion_model();

	// The graph back-end's options: keys of the builder section, defaults of GraphSlamOptions.
	offload_nav::GraphSlamOptions graph_options() const;

	// Applies our overrides and the grid ownership rules to every occupancy-grid definition.
	void patch_initializers(TSetOfMetricMapInitializers& inits) const;

	// x0: the initial pose (nullptr: the origin).
	void build(const CPose2D* x0 = nullptr);

	void insert_into_grid(COccupancyGridMap2D& g, const CObservation2DRangeScan& gscan, const CPose3D& pose,
						  float rmax);

	const COccupancyGridMap2D& best_grid() const;

	SlamCoreOptions opts_;
	mrpt::config::CConfigFileMemory cfg_;
	mrpt::obs::CActionRobotMovement2D::TMotionModelOptions motion_;
	std::unique_ptr<mrpt::slam::CMetricMapBuilderICP> icp_;
	std::unique_ptr<mrpt::slam::CMetricMapBuilderRBPF> rbpf_;
	std::unique_ptr<offload_nav::PoseGraphSlam> graph_;
	std::vector<std::array<double, 4>> track_;	// icp / rbpf: (stamp, x, y, yaw) of every scan
	mutable std::mutex mtx_;

	CPose2D prev_odo_;
	bool have_prev_odo_ = false;
	double prev_stamp_ = 0;
	double stamp_offset_ = 0;
	bool have_prev_stamp_ = false;
	size_t n_updates_ = 0, n_keyframes_ = 0;
	double last_update_ms_ = 0;
	bool last_inserted_ = false;
	double overlap_radius_ = 0.15;
	double min_constraint_ = 8.0;
	size_t min_match_points_ = 0;
	double min_match_fraction_ = -1;  // < 0: min_match_points
	int match_points_ = 0;			  // > 0: ICP decimation derived from the beam count
	double beam_gap_cells_ = 4;
	double min_far_range_cells_ = 0;  // scans whose far hits are nearer are not matched (0: off)
	bool last_degenerate_ = false;
};
