// offload_nav graph SLAM back-end ("graph" method of offload_nav._slam_core): keyframes in an MRPT pose
// graph (mrpt::graphs::CNetworkOfPoses2DInf), consecutive keyframes linked by scan-to-local-map ICP,
// loop-closure edges found by ICP of a new keyframe against the submap around older keyframes that lie
// near it, optimised by MRPT's sparse Levenberg-Marquardt (mrpt::graphslam::optimize_graph_spa_levmarq).
// The occupancy grid is rendered from the keyframes at their optimised poses.
//
// Every threshold that depends on the scanner is derived from the scan (see ScanGeometry): nothing
// here is tuned to one laser.
#pragma once

#include <mrpt/graphs/CNetworkOfPoses.h>
#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/maps/CSimplePointsMap.h>
#include <mrpt/obs/CObservation2DRangeScan.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/slam/CICP.h>

#include "correlative.hpp"
#include "pl_icp.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <tuple>
#include <vector>

namespace offload_nav
{
// Scanner-derived quantities for one scan (see derive()).
struct ScanGeometry
{
	double angle_increment = 0;	 // |rad| between beams
	double range_max = 0;
	double insertion_range = 0;	 // rays written into the grid up to this range (m)
	double point_spacing = 0;	 // matching points thinned to this spacing (m)
	// Beams stay within `beam_gap_cells` cells of each other up to insertion_range: farther, one
	// beam per several cells leaves holes and the angular error of a beam exceeds a cell.
	static ScanGeometry derive(double angle_increment, double range_max, double resolution,
							   double beam_gap_cells);
};

// REP 117 ranges: a hit is finite and in [range_min, range_max); "no return within range_max" is +inf
// or a reading at / beyond range_max (NaN fails r > 0).
inline bool is_hit(float r, double rmin, double rmax) { return std::isfinite(r) && r >= rmin && r < rmax; }

// The q-quantile (0..1) of a scan's hit ranges (no hits: `none`); q = 0.5: how far the scanner
// typically sees here.
double hit_range_quantile(const float* ranges, size_t n, double rmin, double rmax, double q, double none);

// Whether a scan is matched at all: a scanner whose range_max is within `min_cells` grid cells (a
// scan clipped to 1.2 m at 5 cm cells, with min_cells 30) sees no wall far enough to pin its heading
// on (a lever of about a metre) nor any wall's end: matching such scans pulled the pose back along
// every corridor (0.4-1.8 m in 60 s where odometry stayed within 0.05-0.2 m), so they are mapped at
// the odometry pose. A property of the scanner, not of the place: a real laser facing a near wall is
// still matched. min_cells <= 0: every scan is matched.
inline bool reaches_far_enough(double range_max, double resolution, double min_cells)
{
	return !(min_cells > 0) || range_max > min_cells * resolution;
}
inline bool is_no_return(float r, double rmax) { return r > 0 && (std::isinf(r) || r >= rmax); }

// Thin rays from a laser whose beams are more than a cell apart at the range they hit leave holes in
// the walls (0.5-degree beams at 9.5 m, 5 cm cells: 22 of a wall's 36 rows after one scan). This
// marks the cells between consecutive hits on one surface (no farther apart than 2.5 beam gaps) as
// occupied, with the weight of a hit; hits within a cell of each other need nothing. `laser` is the
// laser's pose in the grid's frame; hits beyond `ray_limit` are not walls the grid shows. Every
// method renders its keyframes so (render_scan).
void fill_wall_gaps(mrpt::maps::COccupancyGridMap2D& g, const float* ranges, size_t n, double angle_min,
					double angle_inc, double range_min, double range_max, double ray_limit,
					const mrpt::poses::CPose2D& laser);

// The laser's pose on the base.
struct LaserMount
{
	double x = 0, y = 0, yaw = 0;
};

// cos and sin of each beam's angle angle_min + i * angle_inc, i < n: a scanner's angles repeat scan after
// scan, so they are computed once (per thread, for the last few geometries), with the same arithmetic.
struct BeamTrig
{
	size_t n = 0;
	double angle_min = 0, angle_inc = 0;
	std::vector<double> cos, sin;
};
const BeamTrig& beam_trig(size_t n, double angle_min, double angle_inc);

// A scan's hits as points in the base frame, thinned to geo.point_spacing (beam order); n_hits counts
// every hit; `spacing` gets each point's expected distance to the next on a surface.
std::vector<Point2> scan_points(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
								double range_max, const ScanGeometry& geo, const LaserMount& laser, size_t& n_hits,
								std::vector<float>* spacing);

// An empty grid (a square of `extent` m about the origin; it grows as keyframes need) with the insertion
// options every keyframe renderer uses.
std::unique_ptr<mrpt::maps::COccupancyGridMap2D> new_render_grid(double resolution, double extent);

// Writes one scan into `g` with the base at `pose`: rays up to the insertion range (ScanGeometry),
// "no return" and farther hits clear up to it, gaps along walls filled (fill_wall_gaps).
void render_scan(mrpt::maps::COccupancyGridMap2D& g, const std::vector<float>& ranges, double angle_min,
				 double angle_inc, double range_min, double range_max, double resolution, double beam_gap_cells,
				 const LaserMount& laser, const mrpt::poses::CPose2D& pose);

// The translational std (m) of a PL-ICP match in its weakest direction (see graph_slam.cpp).
double weakest_constraint(const PlIcpResult& r);

inline double norm_xy(const mrpt::poses::CPose2D& p) { return std::hypot(p.x(), p.y()); }

// MRPT's point-to-point CICP as the back-ends' coarse stage: brings a guess that is far off within
// PL-ICP's reach (the points are thinned already: no decimation, no covariance, no RANSAC).
void configure_coarse_icp(mrpt::slam::CICP& icp);

// Whether the pose moved far enough from the last keyframe for a new one: `distance` m (0: `fraction`
// of the scan's median hit range `reach`, clamped to [2 cells, 1 m]) or `angle_deg`.
inline bool keyframe_due(const mrpt::poses::CPose2D& since_last, double distance, double fraction, double reach,
						 double resolution, double angle_deg)
{
	const double d = distance > 0 ? distance : std::clamp(fraction * reach, 2 * resolution, 1.0);
	return norm_xy(since_last) >= d || std::abs(since_last.phi()) >= mrpt::DEG2RAD(angle_deg);
}

// First of the keyframes (each with .path, the path length at it, and .reach, its median hit range) that
// end at `last` and span at most reach_factor x (last's reach) metres of path, at most max_keyframes of
// them: the recent stretch a scan is matched against.
template <class Keyframes>
size_t recent_keyframes_start(const Keyframes& kfs, size_t last, double reach_factor, int max_keyframes)
{
	const double len = reach_factor * kfs[last].reach;
	size_t i = last;
	while (i > 0 && last - i + 1 < size_t(max_keyframes) && kfs[last].path - kfs[i - 1].path <= len) --i;
	return i;
}

struct GraphSlamOptions
{
	double resolution = 0.05;
	double initial_extent = 20;	 // m, the grid's first square (it grows)
	// Keyframe when the pose moved this far / turned this much since the last keyframe (0 = derived:
	// a fraction of the median hit range, so short scans get dense keyframes and long scans sparse).
	double keyframe_distance = 0;
	double keyframe_angle_deg = 10;
	// Fraction of the median hit range between keyframes when keyframe_distance = 0.
	double keyframe_range_fraction = 0.15;
	// Front-end reference: the keyframes of the last local_map_reach x (median hit range) metres of
	// path, at most local_map_max_keyframes of them.
	double local_map_reach = 1.8;
	int local_map_max_keyframes = 40;
	// Beams at most this many cells apart are inserted (ScanGeometry::insertion_range).
	double beam_gap_cells = 4;
	// Scans whose share of hits is below this (of their beams) are not matched: odometry only.
	double min_hit_fraction = 0.05;
	// Scans whose range_max lies within this many grid cells are not matched: odometry only
	// (reaches_far_enough).
	double min_match_range_cells = 0;
	// ICP matches accepted when at least this fraction of the scan's points pair up.
	double min_goodness = 0.5;
	// Loop closures: candidates within radius + growth * path length since them.
	double loop_radius = 3.0;
	double loop_radius_growth = 0.05;
	double loop_radius_max = 8.0;
	// ... at least this much path (m) back, so the candidate is outside the local map.
	double loop_min_path = 10.0;
	// ... matched against the keyframes within loop_submap_reach x (the candidate's median hit range)
	// metres of path on either side of it.
	double loop_submap_reach = 0.9;
	// Correlative search window around the guess: loop_window + loop_radius_growth * path since the
	// candidate (m), at most loop_window_max; heading +- loop_window_phi_deg.
	double loop_window = 0.5;
	double loop_window_max = 4.0;
	double loop_window_phi_deg = 12;
	// A loop is accepted when the correlative score (mean likelihood of the scan's points) reaches
	// loop_min_score, no distinct pose scores within loop_ambiguity of it, and PL-ICP then pairs
	// loop_min_goodness of the points.
	double loop_min_score = 0.45;
	double loop_ambiguity = 0.9;
	double loop_min_goodness = 0.65;
	// ... and the match pins the translation down to this formal std (m) in its weakest direction
	// (a corridor with no door or end in view lets a match slide along it).
	double loop_max_weak_std = 0.02;
	// A confirmed large correction is still refused when more than this share of the recent scans'
	// hits would land in space the old map saw free (a look-alike place: a wall where it saw none).
	double loop_max_conflict = 0.05;
	// A loop match whose correction of the current estimate exceeds loop_outlier_trans / _rot_deg
	// is added only when matches of loop_confirmations different keyframes within loop_confirm_path
	// metres ask for the same correction.
	int loop_confirmations = 3;
	double loop_confirm_path = 5.0;
	// Candidates tried per new keyframe, nearest first.
	int loop_candidates = 2;
	// A loop edge whose residual after optimisation exceeds these is taken out as an outlier.
	double loop_outlier_trans = 0.3;
	double loop_outlier_rot_deg = 4;
	// Std of a scan-matched edge, m and rad alike (one isotropic weight: see add_edge); an edge over
	// scans that did not match gets odom_std_factor times more.
	double edge_std_xy = 0.02;
	double odom_std_factor = 5;
	int optimizer_iterations = 30;
	// Loop edges that agree with the estimate are optimised in batches of this many.
	int optimize_every = 10;
	// Laser on the base.
	double laser_x = 0, laser_y = 0, laser_yaw = 0;
};

class PoseGraphSlam
{
   public:
	explicit PoseGraphSlam(GraphSlamOptions o);

	// One scan (ranges in the laser frame, REP 117 conventions) and the odometry increment since the
	// previous scan. Returns true if the scan became a keyframe.
	bool process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
				 double range_max, const mrpt::poses::CPose2D& odom_increment, double stamp);

	// Starts the map at `x0` (the first keyframe's pose).
	void set_origin(const mrpt::poses::CPose2D& x0) { origin_ = x0; }

	mrpt::poses::CPose2D pose() const { return pose_; }
	// The grid at the optimised keyframe poses (re-rendered when the poses moved).
	const mrpt::maps::COccupancyGridMap2D& grid();
	// Every processed scan's stamp and pose at the current optimised keyframe poses.
	std::vector<std::array<double, 4>> trajectory() const;

	size_t n_keyframes() const { return kfs_.size(); }
	size_t n_loop_edges() const { return n_loop_edges_; }
	size_t n_optimisations() const { return n_optim_; }
	bool last_degenerate() const { return last_unmatched_; }

   private:
	struct Keyframe
	{
		std::vector<float> ranges;	// as given (for rendering)
		double angle_min, angle_inc, range_min, range_max;
		std::vector<Point2> pts;  // thinned hits, base frame (for matching)
		std::vector<Point2> nrm;  // their line normals
		std::vector<uint8_t> nok;
		double path;   // path length at this keyframe (m)
		double reach;  // median range of its hits (m)
	};
	struct Tracked
	{
		double stamp;
		size_t kf;	// keyframe the scan is expressed in
		mrpt::poses::CPose2D rel;
	};

	std::vector<Point2> scan_points(const float* ranges, size_t n, double angle_min, double angle_inc,
									double range_min, double range_max, const ScanGeometry& geo,
									size_t& n_hits, std::vector<float>* spacing) const;
	void submap(size_t first, size_t last, const mrpt::poses::CPose2D& frame, NormalCloud& out) const;
	// PL-ICP from `guess` (with use_prior, held to it along directions the scan leaves free); with
	// coarse, MRPT's point-to-point CICP first brings a farther guess within PL-ICP's reach.
	bool match(const NormalCloud& ref, const std::vector<Point2>& pts, const mrpt::poses::CPose2D& guess,
			   double threshold, double min_goodness, bool coarse, mrpt::poses::CPose2D& out,
			   bool use_prior) const;
	void add_edge(size_t from, size_t to, const mrpt::poses::CPose2D& rel, double std_factor);
	// Adds the loop edges of keyframe k: 0 none, 1 edges that agree with the estimate, 2 a confirmed
	// large correction.
	int close_loops(size_t k);
	int confirm_pending(size_t k);
	bool small_correction(const mrpt::poses::CPose2D& rel, const mrpt::poses::CPose2D& guess) const;
	// PL-ICP of keyframe k against a candidate submap from `start`, with the loop acceptance tests;
	// max_xy > 0 also bounds the correction from `guess` (per axis, and max_phi).
	bool loop_match_ok(const NormalCloud& ref, size_t k, const mrpt::poses::CPose2D& start,
					   const mrpt::poses::CPose2D& guess, double max_xy, double max_phi,
					   mrpt::poses::CPose2D& rel) const;
	std::pair<const LikelihoodGrid&, const LikelihoodGrid&> likelihood_grids(size_t j, size_t first, size_t last,
																			  const NormalCloud& ref,
																			  const CorrelativeOptions& co);
	void optimise();
	size_t local_map_start(size_t last) const;
	void submap_span(size_t j, double half, size_t k, size_t& first, size_t& last) const;
	// Share of the recent scans' hits that, moved by `fix`, land in space the map around j saw free.
	double free_space_conflict(size_t j, size_t k, const mrpt::poses::CPose2D& fix) const;
	void render_keyframe(mrpt::maps::COccupancyGridMap2D& g, const Keyframe& kf,
						 const mrpt::poses::CPose2D& pose) const;
	mrpt::poses::CPose2D node(size_t i) const { return graph_.nodes.at(i); }

	GraphSlamOptions o_;
	mrpt::graphs::CNetworkOfPoses2DInf graph_;
	std::vector<Keyframe> kfs_;
	std::vector<Tracked> track_;
	std::vector<std::pair<size_t, size_t>> loop_edges_;
	struct Pending
	{
		size_t j, k;
		mrpt::poses::CPose2D rel, fix;
	};
	std::vector<Pending> pending_;  // loop matches with large corrections, awaiting confirmation
	struct CachedGrids
	{
		std::tuple<size_t, size_t, size_t, size_t> key;	 // candidate, submap span, optimisation count
		LikelihoodGrid coarse, fine;
	};
	std::vector<CachedGrids> grid_cache_;
	mrpt::poses::CPose2D origin_{0, 0, 0};
	mrpt::poses::CPose2D pose_{0, 0, 0};
	mrpt::poses::CPose2D last_kf_pose_{0, 0, 0};
	NormalCloud local_;
	bool local_dirty_ = true;
	std::unique_ptr<mrpt::maps::COccupancyGridMap2D> grid_;
	size_t rendered_ = 0;  // keyframes in grid_ (all at their current poses)
	bool grid_stale_ = false;
	double path_ = 0;
	bool have_scan_ = false;
	bool last_unmatched_ = false;
	mutable double last_constraint_ = 0;  // weakest_constraint() of the last match
	bool unmatched_since_kf_ = false;
	size_t n_loop_edges_ = 0, n_optim_ = 0;
	int unoptimised_edges_ = 0;
	mrpt::slam::CICP icp_;
};
}  // namespace offload_nav
