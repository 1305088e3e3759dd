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
#include <mrpt/poses/CPose2D.h>
#include <mrpt/slam/CICP.h>

#include "correlative.hpp"
#include "keyframe.hpp"
#include "pl_icp.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <tuple>
#include <utility>
#include <vector>

namespace offload_nav
{
// The graph back-end's options (the front-end's are the common ones); the defaults are slam_graph.ini's.
struct GraphSlamOptions : BackendOptions
{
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
	struct Tracked
	{
		double stamp;
		size_t kf;	// keyframe the scan is expressed in
		mrpt::poses::CPose2D rel;
	};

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
