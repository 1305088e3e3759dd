// offload_nav's Rao-Blackwellised particle filter SLAM ("rbpf" method of offload_nav._slam_core), built
// the way gmapping is (Grisetti et al., "Improved techniques for grid mapping with Rao-Blackwellized
// particle filters", T-RO 2007): every particle is a trajectory with its own map, its proposal is a
// scan match against that map from an odometry sample, and it is weighed by how well the scan fits the
// map at the matched pose.
//
// What differs from gmapping, and why:
//   * A particle's map is its keyframes at its own poses (the scans are shared by all particles, only
//     the poses differ), rendered into an occupancy grid for the best particle only; matching uses the
//     keyframes' points with line normals (PL-ICP, pl_icp.hpp), the graph method's front-end.
//   * The reference a particle matches against is the keyframes of the last few metres of path plus
//     the older keyframes that lie near its pose (a revisit): where its past trajectory puts the old
//     walls in the right place the scan fits both and the particle keeps its weight; where drift put
//     them elsewhere it fits worse and the particle dies at the next resampling. That is how a
//     particle filter closes loops, with no loop search and no optimiser.
//   * The proposal's odometry sample survives the match only along directions the scan leaves free (a
//     corridor's axis: PL-ICP's prior), which is where drift comes from and where particles must
//     differ; elsewhere every particle snaps onto its own map.
// Every distance that depends on the scanner is derived from the scan (scan_geometry.hpp), as in the
// graph method.
#pragma once

#include <mrpt/maps/COccupancyGridMap2D.h>
#include <mrpt/poses/CPose2D.h>
#include <mrpt/slam/CICP.h>

#include "keyframe.hpp"
#include "pl_icp.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <vector>

namespace offload_nav
{
// The particle back-end's options; the defaults are slam_rbpf.ini's, and scan_matching()'s slam_icp.ini's.
struct ParticleSlamOptions : BackendOptions
{
	int particles = 30;
	// A particle's match is against the recent keyframes (BackendOptions::local_map_*) and the older
	// keyframes whose pose in this particle lies within revisit_reach x (median hit range) of its pose
	// (at most revisit_max_keyframes, nearest first).
	double revisit_reach = 1.0;
	int revisit_max_keyframes = 20;
	// Scan points a match uses, at most (every k-th of the thinned hits; 0 = all).
	int max_match_points = 200;
	// Odometry noise of the proposal per scan: std of translation per metre driven, of rotation per
	// radian turned and per metre driven.
	double noise_xy_per_m = 0.1;
	double noise_phi_per_rad = 0.1;
	double noise_phi_per_m = 0.02;
	// Weighing at each keyframe: the mean log-likelihood of the scan's points (Gaussian of their
	// distance to the particle's map, sigma = likelihood_sigma_cells cells, cut at 3 sigma) times
	// likelihood_points (how many independent points a scan is worth: gmapping's obsSigmaGain).
	double likelihood_sigma_cells = 1.0;
	double likelihood_points = 10;
	// Resample when the effective sample size falls below this fraction of the particles.
	double resample_threshold = 0.5;
	uint32_t seed = 0;

	// The "icp" method: one particle and no proposal noise, i.e. plain scan matching (the weighing and
	// resampling options then play no part).
	static ParticleSlamOptions scan_matching()
	{
		ParticleSlamOptions o;
		o.particles = 1;
		o.noise_xy_per_m = o.noise_phi_per_rad = o.noise_phi_per_m = 0;
		return o;
	}
};

class ParticleSlam
{
   public:
	explicit ParticleSlam(ParticleSlamOptions o);

	// One scan (ranges in the laser frame, REP 117 conventions) and the odometry increment since the
	// previous scan. Returns true if the scan became a keyframe.
	bool process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
				 double range_max, const mrpt::poses::CPose2D& odom_increment, double stamp);
	void set_origin(const mrpt::poses::CPose2D& x0) { origin_ = x0; }

	// The most likely particle's pose, grid (rendered incrementally from its keyframes) and path.
	mrpt::poses::CPose2D pose() const { return particles_[best_].pose; }
	const mrpt::maps::COccupancyGridMap2D& grid();
	std::vector<std::array<double, 4>> trajectory() const;

	size_t n_keyframes() const { return kfs_.size(); }
	bool last_degenerate() const { return particles_[best_].unmatched; }

   private:
	struct Particle
	{
		mrpt::poses::CPose2D pose;
		std::vector<mrpt::poses::CPose2D> kf;	   // its pose of every keyframe
		std::vector<mrpt::poses::CPose2D> rel;	   // every scan's pose in its keyframe (track_)
		std::shared_ptr<const NormalCloud> local;  // reference for the next matches (null: rebuild)
		double logw = 0;
		bool unmatched = true;
	};

	void build_local(Particle& p) const;
	double log_likelihood(const NormalCloud& ref, const std::vector<Point2>& pts,
						  const mrpt::poses::CPose2D& pose) const;
	void weigh_and_resample(const std::vector<Point2>& pts);
	double effective_sample_size() const;
	mrpt::poses::CPose2D sample_motion(const mrpt::poses::CPose2D& incr);

	ParticleSlamOptions o_;
	std::vector<Keyframe> kfs_;
	std::vector<Particle> particles_;
	struct Tracked
	{
		double stamp;
		size_t kf;
	};
	std::vector<Tracked> track_;
	size_t best_ = 0;
	mrpt::poses::CPose2D origin_{0, 0, 0};
	mrpt::poses::CPose2D last_kf_pose_{0, 0, 0};  // the best particle's, for the keyframe decision
	double path_ = 0;
	bool have_scan_ = false;
	std::mt19937 rng_;
	mrpt::slam::CICP icp_;
	// The rendered grid: which keyframe poses it holds (the best particle's when rendered).
	std::unique_ptr<mrpt::maps::COccupancyGridMap2D> grid_;
	std::vector<mrpt::poses::CPose2D> rendered_;
};
}  // namespace offload_nav
