// offload_nav RBPF SLAM: see particle_slam.hpp.
#include "particle_slam.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace offload_nav
{
using mrpt::maps::COccupancyGridMap2D;
using mrpt::maps::CSimplePointsMap;
using mrpt::poses::CPose2D;

ParticleSlam::ParticleSlam(ParticleSlamOptions o) : o_(o), rng_(o.seed)
{
	if (!(o_.resolution > 0)) throw std::invalid_argument("rbpf SLAM: resolution must be > 0");
	if (o_.particles < 1) throw std::invalid_argument("rbpf SLAM: particles must be >= 1");
	particles_.resize(static_cast<size_t>(o_.particles));
	configure_coarse_icp(icp_);
}

CPose2D ParticleSlam::sample_motion(const CPose2D& incr)
{
	const double d = norm_xy(incr), a = std::abs(incr.phi());
	std::normal_distribution<double> n01(0.0, 1.0);
	const double sxy = o_.noise_xy_per_m * d;
	const double sphi = o_.noise_phi_per_rad * a + o_.noise_phi_per_m * d;
	return incr + CPose2D(sxy * n01(rng_), sxy * n01(rng_), sphi * n01(rng_));
}

void ParticleSlam::build_local(Particle& p) const
{
	auto cloud = std::make_shared<NormalCloud>();
	const size_t last = kfs_.size() - 1;
	const size_t first = recent_keyframes_start(kfs_, last, o_.local_map_reach, o_.local_map_max_keyframes);
	size_t recent = 0;
	for (size_t k = first; k <= last; ++k) recent += kfs_[k].pts.size();
	cloud->reserve(recent);
	for (size_t k = first; k <= last; ++k) cloud->add(kfs_[k].pts, kfs_[k].nrm, kfs_[k].nok, p.kf[k]);
	// Revisits: older keyframes near this particle's pose, nearest first.
	const double radius = o_.revisit_reach * kfs_[last].reach;
	std::vector<std::pair<double, size_t>> near;
	for (size_t k = 0; k < first; ++k)
	{
		const double d = norm_xy(p.kf[k] - p.pose);
		if (d <= radius) near.push_back({d, k});
	}
	std::sort(near.begin(), near.end());
	if (near.size() > size_t(std::max(0, o_.revisit_max_keyframes))) near.resize(size_t(o_.revisit_max_keyframes));
	size_t total = cloud->size();
	for (const auto& [d, k] : near) total += kfs_[k].pts.size();
	cloud->reserve(total);
	for (const auto& [d, k] : near) cloud->add(kfs_[k].pts, kfs_[k].nrm, kfs_[k].nok, p.kf[k]);
	cloud->finish();
	p.local = std::move(cloud);
}

double ParticleSlam::log_likelihood(const NormalCloud& ref, const std::vector<Point2>& pts, const CPose2D& pose) const
{
	if (ref.size() == 0 || pts.empty()) return 0.0;
	const double sigma = o_.likelihood_sigma_cells * o_.resolution, cut = 3 * sigma;
	const double c = std::cos(pose.phi()), s = std::sin(pose.phi());
	double sum = 0;
	for (const auto& q : pts)
	{
		const double wx = pose.x() + c * q[0] - s * q[1], wy = pose.y() + s * q[0] + c * q[1];
		float d2;
		size_t j;
		// nothing within 1.01 x the cut: the distance counts as the cut, as min(d, cut) made it
		if (!ref.nearest(static_cast<float>(wx), static_cast<float>(wy), static_cast<float>(1.0201 * cut * cut), j, d2))
		{
			sum += -0.5 * cut * cut / (sigma * sigma);
			continue;
		}
		double d = std::sqrt(double(d2));
		if (d < cut && ref.ok[j])
		{
			// On a line: the distance across it (sampling along a wall is not an error).
			const float rx = ref.xy[j][0], ry = ref.xy[j][1];
			d = std::abs(ref.normals[j][0] * (wx - rx) + ref.normals[j][1] * (wy - ry));
		}
		d = std::min(d, cut);
		sum += -0.5 * d * d / (sigma * sigma);
	}
	return sum / pts.size();
}

double ParticleSlam::effective_sample_size() const
{
	double mx = -std::numeric_limits<double>::infinity();
	for (const auto& p : particles_) mx = std::max(mx, p.logw);
	double s = 0, s2 = 0;
	for (const auto& p : particles_)
	{
		const double w = std::exp(p.logw - mx);
		s += w, s2 += w * w;
	}
	return s2 > 0 ? s * s / s2 : 0.0;
}

void ParticleSlam::weigh_and_resample(const std::vector<Point2>& pts)
{
	if (particles_.size() == 1)
	{
		// One particle (icp): its weight, normalised below, is 0 whatever the likelihood is.
		particles_[0].logw = 0;
		best_ = 0;
		return;
	}
	for (auto& p : particles_)
		if (p.local) p.logw += o_.likelihood_points * log_likelihood(*p.local, pts, p.pose);
	double mx = -std::numeric_limits<double>::infinity();
	for (const auto& p : particles_) mx = std::max(mx, p.logw);
	for (auto& p : particles_) p.logw -= mx;  // the best has log-weight 0
	const size_t n = particles_.size();
	if (n > 1 && effective_sample_size() < o_.resample_threshold * n)
	{
		// Low-variance (systematic) resampling.
		std::vector<double> w(n);
		for (size_t i = 0; i < n; ++i) w[i] = std::exp(particles_[i].logw);
		const double total = std::accumulate(w.begin(), w.end(), 0.0);
		std::uniform_real_distribution<double> u(0.0, total / n);
		double r = u(rng_), acc = w[0];
		std::vector<Particle> next;
		next.reserve(n);
		size_t i = 0;
		for (size_t m = 0; m < n; ++m)
		{
			const double target = r + m * total / n;
			while (target > acc && i + 1 < n) acc += w[++i];
			next.push_back(particles_[i]);
			next.back().logw = 0;
		}
		particles_ = std::move(next);
	}
	best_ = 0;
	for (size_t i = 1; i < n; ++i)
		if (particles_[i].logw > particles_[best_].logw) best_ = i;
}

bool ParticleSlam::process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
						   double range_max, const CPose2D& odom_increment, double stamp)
{
	const ScanGeometry geo = ScanGeometry::derive(angle_inc, range_max, o_.resolution, o_.beam_gap_cells);
	size_t n_hits = 0;
	std::vector<float> spacing;
	auto pts = scan_points(ranges, n, angle_min, angle_inc, range_min, range_max, geo, o_.laser, n_hits, &spacing);
	const bool first = !have_scan_;
	have_scan_ = true;
	if (!first) path_ += norm_xy(odom_increment);
	const double reach = hit_range_quantile(ranges, n, range_min, range_max, 0.5, range_max);
	const bool sees_far = reaches_far_enough(range_max, o_.resolution, o_.min_match_range_cells);
	const bool matchable =
		!first && n_hits >= std::max<size_t>(10, static_cast<size_t>(o_.min_hit_fraction * n)) && sees_far;
	const bool moved = norm_xy(odom_increment) > 1e-6 || std::abs(odom_increment.phi()) > 1e-6;

	// The points the proposals match: every k-th of the thinned hits, at most max_match_points.
	std::vector<Point2> sparse;
	const std::vector<Point2>* mp = &pts;
	if (o_.max_match_points > 0 && pts.size() > size_t(o_.max_match_points))
	{
		const size_t step = (pts.size() + o_.max_match_points - 1) / o_.max_match_points;
		for (size_t i = 0; i < pts.size(); i += step) sparse.push_back(pts[i]);
		mp = &sparse;
	}
	const std::vector<Point2>& match_pts = *mp;

	// --- proposal: an odometry sample, then the scan matched against the particle's own map
	for (auto& p : particles_)
	{
		if (first)
		{
			p.pose = origin_;
			continue;
		}
		// Noise only where a match follows: a standing robot's particles, or those of scans that see
		// nothing to match, would spread with nothing to weigh them.
		const CPose2D prior = p.pose + (moved && matchable ? sample_motion(odom_increment) : odom_increment);
		p.pose = prior;
		p.unmatched = true;
		if (!matchable || !p.local || p.local->size() < 10 || pts.size() < 10) continue;
		PlIcpOptions po;
		po.max_pair_dist = 0.3;
		po.min_pair_dist = 2 * o_.resolution;
		po.huber = o_.resolution;
		po.prior_std_xy = 0.1;
		po.prior_std_phi = mrpt::DEG2RAD(5.0);
		PlIcpResult r = pl_icp(*p.local, match_pts, prior, prior, po);
		if (r.paired < 10 || r.goodness < o_.min_goodness)
		{
			// Farther off (a wheel slip, a fast turn): MRPT's CICP brings the guess within reach.
			CSimplePointsMap scan;
			scan.reserve(pts.size());
			for (const auto& q : match_pts) scan.insertPointFast(q[0], q[1], 0);
			scan.mark_as_modified();
			auto& icp = const_cast<mrpt::slam::CICP&>(icp_);
			icp.options.thresholdDist = 0.3;
			icp.options.thresholdAng = mrpt::DEG2RAD(1.0);
			icp.options.smallestThresholdDist = 2 * o_.resolution;
			mrpt::slam::CICP::TReturnInfo info;
			const auto pdf = icp.Align(&p.local->points_map(), &scan, prior, info);
			if (!pdf || info.goodness < 0.5 * o_.min_goodness) continue;
			po.max_pair_dist = 4 * o_.resolution;
			r = pl_icp(*p.local, match_pts, pdf->getMeanVal(), prior, po);
			if (r.paired < 10 || r.goodness < o_.min_goodness) continue;
		}
		if (!std::isfinite(r.pose.x()) || !std::isfinite(r.pose.y()) || !std::isfinite(r.pose.phi())) continue;
		p.pose = r.pose;
		p.unmatched = false;
	}

	// --- keyframe? (one decision for all particles: the keyframes are shared, the poses are not)
	bool inserted = first;
	if (!first)
	{
		const CPose2D d = particles_[best_].pose - last_kf_pose_;
		inserted = keyframe_due(d, o_.keyframe_distance, o_.keyframe_range_fraction, reach, o_.resolution,
							   o_.keyframe_angle_deg);
	}
	if (inserted)
	{
		if (!first && matchable) weigh_and_resample(match_pts);
		// A scan too short to be matched is no reference either (its points would be all the map a
		// robot with that scanner has, and none of its scans is matched): it keeps no points.
		kfs_.push_back(make_keyframe(ranges, n, angle_min, angle_inc, range_min, range_max, std::move(pts), spacing,
									 sees_far, path_, reach));
		for (auto& p : particles_)
		{
			p.kf.push_back(p.pose);
			build_local(p);
		}
		last_kf_pose_ = particles_[best_].pose;
		// One particle: its keyframes are rendered once, now, and their ranges freed (see grid()).
		if (particles_.size() == 1) grid();
	}
	const size_t kf = kfs_.size() - 1;
	track_.push_back({stamp, kf});
	for (auto& p : particles_) p.rel.push_back(p.pose - p.kf[kf]);
	return inserted;
}

const COccupancyGridMap2D& ParticleSlam::grid()
{
	const auto& kf = particles_[best_].kf;
	// Re-render from scratch when the best particle's history differs from what the grid holds
	// (another particle is best now); otherwise add its new keyframes only.
	bool same = grid_ && rendered_.size() <= kf.size();
	for (size_t i = 0; same && i < rendered_.size(); ++i)
		same = rendered_[i].x() == kf[i].x() && rendered_[i].y() == kf[i].y() && rendered_[i].phi() == kf[i].phi();
	if (!same)
	{
		grid_ = new_render_grid(o_.resolution, o_.initial_extent);
		rendered_.clear();
	}
	for (size_t i = rendered_.size(); i < kf.size(); ++i)
	{
		render_keyframe(*grid_, kfs_[i], o_, kf[i]);
		rendered_.push_back(kf[i]);
		// One particle: its history never changes, so the grid is never re-rendered and the ranges
		// are not needed again (a 720-beam keyframe keeps 3 kB fewer; matching uses the points).
		if (particles_.size() == 1) std::vector<float>().swap(kfs_[i].ranges);
	}
	return *grid_;
}

std::vector<std::array<double, 4>> ParticleSlam::trajectory() const
{
	const Particle& p = particles_[best_];
	std::vector<std::array<double, 4>> out;
	out.reserve(track_.size());
	for (size_t i = 0; i < track_.size(); ++i)
	{
		const CPose2D q = p.kf[track_[i].kf] + p.rel[i];
		out.push_back({track_[i].stamp, q.x(), q.y(), q.phi()});
	}
	return out;
}
}  // namespace offload_nav
