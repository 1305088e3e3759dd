// offload_nav graph SLAM back-end: see graph_slam.hpp.
#include "graph_slam.hpp"

#include <mrpt/graphslam/levmarq.h>
#include <mrpt/poses/CPose3D.h>
#include <mrpt/poses/CPosePDFGaussianInf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>

namespace offload_nav
{
using mrpt::maps::COccupancyGridMap2D;
using mrpt::maps::CSimplePointsMap;
using mrpt::obs::CObservation2DRangeScan;
using mrpt::poses::CPose2D;
using mrpt::poses::CPose3D;

const BeamTrig& beam_trig(size_t n, double angle_min, double angle_inc)
{
	thread_local std::array<BeamTrig, 4> cache;
	thread_local size_t next = 0;
	for (const auto& b : cache)
		if (b.n == n && b.angle_min == angle_min && b.angle_inc == angle_inc && b.cos.size() == n) return b;
	BeamTrig& b = cache[next];
	next = (next + 1) % cache.size();
	b.n = n, b.angle_min = angle_min, b.angle_inc = angle_inc;
	b.cos.resize(n), b.sin.resize(n);
	for (size_t i = 0; i < n; ++i)
	{
		const double a = angle_min + i * angle_inc;
		b.cos[i] = std::cos(a), b.sin[i] = std::sin(a);
	}
	return b;
}

void fill_wall_gaps(COccupancyGridMap2D& g, const float* ranges, size_t n, double angle_min, double angle_inc,
					double range_min, double range_max, double ray_limit, const CPose2D& laser)
{
	const double res = g.getResolution(), inc = std::abs(angle_inc);
	if (!(ray_limit * inc > res)) return;  // beams never a cell apart: thin rays leave no holes
	// The update of a hit: MRPT applies its occupied log-odds three times per hit (see slam_*.ini).
	const float p_free = 1.0f - g.insertionOptions.maxOccupancyUpdateCertainty;
	const double c = std::cos(laser.phi()), s = std::sin(laser.phi());
	const BeamTrig& trig = beam_trig(n, angle_min, angle_inc);
	const auto end_point = [&](size_t i, double& x, double& y) {
		const double r = ranges[i];
		const double lx = r * trig.cos[i], ly = r * trig.sin[i];
		x = laser.x() + c * lx - s * ly, y = laser.y() + s * lx + c * ly;
	};
	const auto wall = [&](size_t i) { return is_hit(ranges[i], range_min, range_max) && ranges[i] < ray_limit; };
	for (size_t i = 0; i + 1 < n; ++i)
	{
		if (!wall(i) || !wall(i + 1)) continue;
		double ax, ay, bx, by;
		end_point(i, ax, ay);
		end_point(i + 1, bx, by);
		const double d = std::hypot(bx - ax, by - ay);
		if (d <= res || d > 2.5 * std::max(ranges[i], ranges[i + 1]) * inc) continue;
		const int steps = static_cast<int>(std::ceil(2 * d / res));
		const int ca = g.x2idx(ax), ra = g.y2idx(ay), cb = g.x2idx(bx), rb = g.y2idx(by);
		int last_x = ca, last_y = ra;
		for (int k = 1; k < steps; ++k)
		{
			const double t = double(k) / steps;
			const int cx = g.x2idx(ax + t * (bx - ax)), cy = g.y2idx(ay + t * (by - ay));
			if ((cx == last_x && cy == last_y) || (cx == ca && cy == ra) || (cx == cb && cy == rb)) continue;
			last_x = cx, last_y = cy;
			if (cx < 0 || cy < 0 || cx >= int(g.getSizeX()) || cy >= int(g.getSizeY())) continue;
			for (int rep = 0; rep < 3; ++rep) g.updateCell(cx, cy, p_free);
		}
	}
}

void configure_coarse_icp(mrpt::slam::CICP& icp)
{
	auto& io = icp.options;
	io.ICP_algorithm = mrpt::slam::icpClassic;
	io.maxIterations = 60;
	io.ALFA = 0.5;
	io.onlyUniqueRobust = false;
	io.corresponding_points_decimation = 1;	 // points are thinned already
	io.skip_cov_calculation = true;
	io.skip_quality_calculation = true;
	io.doRANSAC = false;
}

ScanGeometry ScanGeometry::derive(double angle_increment, double range_max, double resolution,
								  double beam_gap_cells)
{
	ScanGeometry g;
	g.angle_increment = std::abs(angle_increment);
	g.range_max = range_max;
	// Beams are r * dtheta apart at range r: beyond beam_gap_cells cells the grid gets holes between
	// rays and a beam's angular error spans cells, so rays are written up to there.
	g.insertion_range = std::min(range_max, beam_gap_cells * resolution / g.angle_increment);
	// Matching points no denser than one a cell: denser points add cost, not information.
	g.point_spacing = resolution;
	return g;
}

PoseGraphSlam::PoseGraphSlam(GraphSlamOptions o) : o_(o)
{
	if (!(o_.resolution > 0)) throw std::invalid_argument("graph SLAM: resolution must be > 0");
	graph_.root = 0;
	configure_coarse_icp(icp_);
}

double hit_range_quantile(const float* ranges, size_t n, double rmin, double rmax, double q, double none)
{
	std::vector<float> hr;
	hr.reserve(n);
	for (size_t i = 0; i < n; ++i)
		if (is_hit(ranges[i], rmin, rmax)) hr.push_back(ranges[i]);
	if (hr.empty()) return none;
	const size_t k = std::min(hr.size() - 1, static_cast<size_t>(q * hr.size()));
	std::nth_element(hr.begin(), hr.begin() + k, hr.end());
	return hr[k];
}

std::vector<Point2> PoseGraphSlam::scan_points(const float* ranges, size_t n, double angle_min, double angle_inc,
												double range_min, double range_max, const ScanGeometry& geo,
												size_t& n_hits, std::vector<float>* spacing) const
{
	return offload_nav::scan_points(ranges, n, angle_min, angle_inc, range_min, range_max, geo,
									{o_.laser_x, o_.laser_y, o_.laser_yaw}, n_hits, spacing);
}

std::vector<Point2> scan_points(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
								double range_max, const ScanGeometry& geo, const LaserMount& laser, size_t& n_hits,
								std::vector<float>* spacing)
{
	std::vector<Point2> out;
	out.reserve(n);
	n_hits = 0;
	const double cl = std::cos(laser.yaw), sl = std::sin(laser.yaw);
	const BeamTrig& trig = beam_trig(n, angle_min, angle_inc);
	double lx = std::numeric_limits<double>::quiet_NaN(), ly = lx;
	const double d2min = geo.point_spacing * geo.point_spacing;
	for (size_t i = 0; i < n; ++i)
	{
		const float r = ranges[i];
		if (!is_hit(r, range_min, range_max)) continue;
		++n_hits;
		const double px = r * trig.cos[i], py = r * trig.sin[i];
		const double bx = laser.x + cl * px - sl * py, by = laser.y + sl * px + cl * py;
		if (!std::isnan(lx) && (bx - lx) * (bx - lx) + (by - ly) * (by - ly) < d2min) continue;
		out.push_back({static_cast<float>(bx), static_cast<float>(by)});
		// Expected distance to the next point on a surface: the beam gap at this range, or the thinning.
		if (spacing) spacing->push_back(static_cast<float>(std::max(geo.point_spacing, r * geo.angle_increment)));
		lx = bx, ly = by;
	}
	return out;
}

void PoseGraphSlam::submap(size_t first, size_t last, const CPose2D& frame, NormalCloud& out) const
{
	out.clear();
	const CPose2D inv = CPose2D() - frame;
	size_t total = 0;
	for (size_t k = first; k <= last && k < kfs_.size(); ++k) total += kfs_[k].pts.size();
	out.reserve(total);
	for (size_t k = first; k <= last && k < kfs_.size(); ++k)
		out.add(kfs_[k].pts, kfs_[k].nrm, kfs_[k].nok, inv + node(k));
	out.finish();
}

// How well a match pins the translation down in its weakest direction: the smaller eigenvalue of
// the translational block of the line residuals' information, as a std (m). A corridor seen without
// doors or ends leaves its axis free (a large std): such a loop match could slide along it.
double weakest_constraint(const PlIcpResult& r)
{
	const double a = r.hessian(0, 0), b = r.hessian(0, 1), c = r.hessian(1, 1);
	const double lmin = 0.5 * (a + c) - std::sqrt(0.25 * (a - c) * (a - c) + b * b);
	return lmin > 0 ? 1.0 / std::sqrt(lmin) : std::numeric_limits<double>::infinity();
}

bool PoseGraphSlam::match(const NormalCloud& ref, const std::vector<Point2>& pts, const CPose2D& guess,
						  double threshold, double min_goodness, bool coarse, CPose2D& out, bool use_prior) const
{
	if (ref.size() < 10 || pts.size() < 10) return false;
	CPose2D start = guess;
	if (coarse)
	{
		CSimplePointsMap scan;
		scan.reserve(pts.size());
		for (const auto& q : pts) scan.insertPointFast(q[0], q[1], 0);
		scan.mark_as_modified();
		auto& icp = const_cast<mrpt::slam::CICP&>(icp_);
		icp.options.thresholdDist = threshold;
		icp.options.thresholdAng = mrpt::DEG2RAD(1.0);
		icp.options.smallestThresholdDist = 2 * o_.resolution;
		mrpt::slam::CICP::TReturnInfo info;
		const auto pdf = icp.Align(&ref.points_map(), &scan, guess, info);
		if (!pdf || info.goodness < 0.5 * min_goodness) return false;
		start = pdf->getMeanVal();
	}
	PlIcpOptions po;
	po.max_pair_dist = coarse ? 4 * o_.resolution : threshold;
	po.min_pair_dist = 2 * o_.resolution;
	po.huber = o_.resolution;
	// The guess is dead-reckoned (front-end): it holds along directions the scan does not constrain.
	if (use_prior)
	{
		po.prior_std_xy = 0.1;
		po.prior_std_phi = mrpt::DEG2RAD(5.0);
	}
	const PlIcpResult r = pl_icp(ref, pts, start, guess, po);
	if (r.paired < 10 || r.goodness < min_goodness) return false;
	out = r.pose;
	last_constraint_ = weakest_constraint(r);
	return std::isfinite(out.x()) && std::isfinite(out.y()) && std::isfinite(out.phi());
}

void PoseGraphSlam::add_edge(size_t from, size_t to, const CPose2D& rel, double std_factor)
{
	// Isotropic information, one weight for all edges: MRPT 2.5's optimize_graph_spa_levmarq accepts
	// a step when the UNweighted squared error falls (levmarq.h), so any other weighting makes it
	// reject steps that improve the weighted objective and stall short of the optimum. Where the
	// chain may bend is then set by where it has more edges (keyframes every keyframe_angle_deg).
	mrpt::math::CMatrixDouble33 inf;
	inf.setZero();
	const double sd = o_.edge_std_xy * std_factor;
	inf(0, 0) = inf(1, 1) = inf(2, 2) = 1.0 / (sd * sd);
	graph_.insertEdge(from, to, mrpt::poses::CPosePDFGaussianInf(rel, inf));
}

bool PoseGraphSlam::process(const float* ranges, size_t n, double angle_min, double angle_inc,
							double range_min, double range_max, const CPose2D& odom_increment, double stamp)
{
	const ScanGeometry geo = ScanGeometry::derive(angle_inc, range_max, o_.resolution, o_.beam_gap_cells);
	size_t n_hits = 0;
	std::vector<float> spacing;
	auto pts = scan_points(ranges, n, angle_min, angle_inc, range_min, range_max, geo, n_hits, &spacing);
	const bool first = !have_scan_;
	const CPose2D prior = first ? origin_ : pose_ + odom_increment;
	if (!first) path_ += norm_xy(odom_increment);
	have_scan_ = true;

	// How far the scanner sees here (median of the hits; no hits: its range) sets every spacing, so
	// consecutive keyframes and the local map overlap alike for a 1 m and a 40 m scan.
	const double reach = hit_range_quantile(ranges, n, range_min, range_max, 0.5, range_max);
	const bool sees_far = reaches_far_enough(range_max, o_.resolution, o_.min_match_range_cells);

	// --- front-end: scan to the local map of the last keyframes
	last_unmatched_ = true;
	pose_ = prior;
	if (!first && n_hits >= std::max<size_t>(10, static_cast<size_t>(o_.min_hit_fraction * n)) && sees_far)
	{
		if (local_dirty_)
		{
			const size_t last = kfs_.size() - 1;
			submap(local_map_start(last), last, CPose2D(), local_);
			local_dirty_ = false;
		}
		CPose2D m;
		// The prior is dead-reckoned over one scan: a few cm off, a few dm and degrees after a wheel slip
		// or a fast turn, which MRPT's CICP (pairing distance growing with range) brings within reach.
		if (match(local_, pts, prior, 0.3, o_.min_goodness, true, m, true))
		{
			pose_ = m;
			last_unmatched_ = false;
		}
	}
	unmatched_since_kf_ = unmatched_since_kf_ || last_unmatched_;

	// --- keyframe?
	bool inserted = first;
	if (!first)
	{
		const CPose2D d = pose_ - last_kf_pose_;
		inserted = keyframe_due(d, o_.keyframe_distance, o_.keyframe_range_fraction, reach, o_.resolution,
							   o_.keyframe_angle_deg);
	}
	if (inserted)
	{
		Keyframe kf;
		kf.ranges.assign(ranges, ranges + n);
		kf.angle_min = angle_min;
		kf.angle_inc = angle_inc;
		kf.range_min = range_min;
		kf.range_max = range_max;
		line_normals(pts, spacing, 3, kf.nrm, kf.nok);
		kf.pts = std::move(pts);
		kf.pts.shrink_to_fit();	// scan_points reserved one per beam: 11.5 kB at 1440 beams
		kf.path = path_;
		kf.reach = reach;
		const size_t k = kfs_.size();
		kfs_.push_back(std::move(kf));
		graph_.nodes[k] = pose_;
		if (k > 0)
			add_edge(k - 1, k, pose_ - node(k - 1), unmatched_since_kf_ ? o_.odom_std_factor : 1.0);
		local_dirty_ = true;
		if (k > 0)
		{
			// A large correction is applied at once; edges that agree with the estimate can wait for a
			// few more (each optimisation of a large graph costs milliseconds).
			const int closed = close_loops(k);
			if (closed == 1) ++unoptimised_edges_;
			if (closed == 2 || unoptimised_edges_ >= o_.optimize_every) optimise();
		}
		pose_ = node(k);
		last_kf_pose_ = pose_;
		unmatched_since_kf_ = false;
	}
	const size_t kf = kfs_.size() - 1;
	track_.push_back({stamp, kf, pose_ - node(kf)});
	return inserted;
}
}  // namespace offload_nav

namespace offload_nav
{
int PoseGraphSlam::close_loops(size_t k)
{
	const CPose2D pk = node(k);
	const double path_k = kfs_[k].path;
	struct Cand
	{
		double d;
		size_t j;
	};
	std::vector<Cand> cands;
	for (size_t j = 0; j < k; ++j)
	{
		const double gap = path_k - kfs_[j].path;
		if (gap < o_.loop_min_path) continue;
		// Drift grows with the path travelled since j: so does the search radius.
		const double radius = std::min(o_.loop_radius_max, o_.loop_radius + o_.loop_radius_growth * gap);
		const double d = norm_xy(pk - node(j));
		if (d <= radius) cands.push_back({d, j});
	}
	std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) { return a.d < b.d; });
	std::vector<size_t> tried;
	int added = 0;
	for (const auto& c : cands)
	{
		if (static_cast<int>(tried.size()) >= o_.loop_candidates) break;
		// Spread the attempts over different places, not neighbours of one keyframe.
		const double half = o_.loop_submap_reach * kfs_[c.j].reach;
		bool near_tried = false;
		for (size_t t : tried)
			if (std::abs(kfs_[c.j].path - kfs_[t].path) <= half) near_tried = true;
		if (near_tried) continue;
		tried.push_back(c.j);
		size_t first, last;
		submap_span(c.j, half, k, first, last);
		NormalCloud ref;
		submap(first, last, node(c.j), ref);
		const CPose2D guess = pk - node(c.j);
		CPose2D rel;
		// Where the map is closed already, the estimate is right: PL-ICP from it settles the match.
		if (loop_match_ok(ref, k, guess, guess, 0.0, 0.0, rel) && small_correction(rel, guess))
		{
			add_edge(c.j, k, rel, 1.0);
			loop_edges_.push_back({c.j, k});
			++n_loop_edges_;
			added = std::max(added, 1);
			continue;
		}
		// Otherwise search the drift window exhaustively (correlative matching), then refine.
		const double gap = path_k - kfs_[c.j].path;
		CorrelativeOptions co;
		co.window_xy = std::min(o_.loop_window_max, o_.loop_window + o_.loop_radius_growth * gap);
		co.window_phi = mrpt::DEG2RAD(o_.loop_window_phi_deg);
		co.fine_res = o_.resolution;
		co.fine_sigma = 1.5 * o_.resolution;
		co.coarse_res = co.coarse_sigma = 5 * o_.resolution;
		co.ambiguity = o_.loop_ambiguity;
		const CorrelativeResult cm = correlative_match(likelihood_grids(c.j, first, last, ref, co).first,
													   likelihood_grids(c.j, first, last, ref, co).second,
													   kfs_[k].pts, guess, co);
		if (cm.score < o_.loop_min_score || cm.ambiguous) continue;
		if (!loop_match_ok(ref, k, cm.pose, guess, co.window_xy + co.coarse_res,
						   co.window_phi + mrpt::DEG2RAD(1.0), rel))
			continue;
		if (small_correction(rel, guess))
		{
			add_edge(c.j, k, rel, 1.0);
			loop_edges_.push_back({c.j, k});
			++n_loop_edges_;
			added = std::max(added, 1);
			continue;
		}
		// A large correction: kept pending until loop_confirmations matches over the next keyframes
		// ask for the same correction (a wrong match in a look-alike place rarely keeps agreeing).
		// `fix` moves the current estimate to where the match puts k.
		pending_.push_back({c.j, k, rel, (node(c.j) + rel) + (CPose2D() - pk)});
	}
	return std::max(added, confirm_pending(k));
}

bool PoseGraphSlam::small_correction(const CPose2D& rel, const CPose2D& guess) const
{
	const CPose2D d = rel - guess;
	return norm_xy(d) <= o_.loop_outlier_trans && std::abs(d.phi()) <= mrpt::DEG2RAD(o_.loop_outlier_rot_deg);
}

bool PoseGraphSlam::loop_match_ok(const NormalCloud& ref, size_t k, const CPose2D& start, const CPose2D& guess,
								  double max_xy, double max_phi, CPose2D& rel) const
{
	if (!match(ref, kfs_[k].pts, start, 4 * o_.resolution, o_.loop_min_goodness, false, rel, false)) return false;
	// A match that leaves a direction free (a corridor with no door or end in view) could slide.
	if (last_constraint_ > o_.loop_max_weak_std) return false;
	// The drift since j bounds the correction: farther, ICP slid out of the searched window.
	if (max_xy > 0 && (std::abs(rel.x() - guess.x()) > max_xy || std::abs(rel.y() - guess.y()) > max_xy ||
					   std::abs(mrpt::math::wrapToPi(rel.phi() - guess.phi())) > max_phi))
		return false;
	return true;
}

std::pair<const LikelihoodGrid&, const LikelihoodGrid&> PoseGraphSlam::likelihood_grids(
	size_t j, size_t first, size_t last, const NormalCloud& ref, const CorrelativeOptions& co)
{
	// Consecutive keyframes try the same places: a submap's grids are kept until the graph moves.
	const auto key = std::make_tuple(j, first, last, n_optim_);
	auto it = std::find_if(grid_cache_.begin(), grid_cache_.end(), [&](const CachedGrids& g) { return g.key == key; });
	if (it == grid_cache_.end())
	{
		const std::vector<Point2>& pts = ref.xy;
		if (grid_cache_.size() >= 8) grid_cache_.erase(grid_cache_.begin());
		grid_cache_.push_back(
			{key, LikelihoodGrid(pts, co.coarse_res, co.coarse_sigma), LikelihoodGrid(pts, co.fine_res, co.fine_sigma)});
		it = grid_cache_.end() - 1;
	}
	return {it->coarse, it->fine};
}

int PoseGraphSlam::confirm_pending(size_t k)
{
	const CPose2D pk = node(k);
	// Forget pending matches from too long ago, then look for a group that agrees with the newest.
	while (!pending_.empty() && kfs_[k].path - kfs_[pending_.front().k].path > o_.loop_confirm_path)
		pending_.erase(pending_.begin());
	if (pending_.empty() || pending_.back().k != k) return 0;
	const Pending last = pending_.back();
	std::vector<size_t> group, kfs_seen;
	for (size_t i = 0; i < pending_.size(); ++i)
	{
		// Same correction: the two fixes put keyframe k at the same pose.
		const CPose2D d = (pending_[i].fix + pk) - (last.fix + pk);
		if (norm_xy(d) > o_.loop_outlier_trans || std::abs(d.phi()) > mrpt::DEG2RAD(o_.loop_outlier_rot_deg)) continue;
		group.push_back(i);
		if (std::find(kfs_seen.begin(), kfs_seen.end(), pending_[i].k) == kfs_seen.end())
			kfs_seen.push_back(pending_[i].k);
	}
	if (static_cast<int>(kfs_seen.size()) < o_.loop_confirmations) return 0;
	const bool consistent = free_space_conflict(last.j, k, last.fix) <= o_.loop_max_conflict;
	for (auto it = group.rbegin(); it != group.rend(); ++it)
	{
		const Pending& p = pending_[*it];
		if (consistent)
		{
			add_edge(p.j, p.k, p.rel, 1.0);
			loop_edges_.push_back({p.j, p.k});
			++n_loop_edges_;
		}
		pending_.erase(pending_.begin() + *it);
	}
	return consistent ? 2 : 0;
}

size_t PoseGraphSlam::local_map_start(size_t last) const
{
	return recent_keyframes_start(kfs_, last, o_.local_map_reach, o_.local_map_max_keyframes);
}

void PoseGraphSlam::submap_span(size_t j, double half, size_t k, size_t& first, size_t& last) const
{
	// Keyframes within `half` metres of path of j, none of them recent (outside k's local map).
	first = last = j;
	while (first > 0 && kfs_[j].path - kfs_[first - 1].path <= half) --first;
	while (last + 1 < k && kfs_[last + 1].path - kfs_[j].path <= half &&
		   kfs_[k].path - kfs_[last + 1].path >= o_.loop_min_path)
		++last;
}

double PoseGraphSlam::free_space_conflict(size_t j, size_t k, const CPose2D& fix) const
{
	// The old map around j, as a grid ...
	size_t first, last;
	submap_span(j, 2 * o_.loop_submap_reach * kfs_[j].reach, k, first, last);
	COccupancyGridMap2D g(-1, 1, -1, 1, static_cast<float>(o_.resolution));
	for (size_t i = first; i <= last; ++i) render_keyframe(g, kfs_[i], node(i));
	// ... and the recent scans moved by the proposed correction: a hit where the old map saw free
	// space (no occupied cell within 2 cells) contradicts the closure.
	const int m = 2;
	size_t n = 0, bad = 0;
	for (size_t i = local_map_start(k); i <= k; ++i)
	{
		const CPose2D p = fix + node(i);
		const double c = std::cos(p.phi()), s = std::sin(p.phi());
		for (const auto& q : kfs_[i].pts)
		{
			const int cx = g.x2idx(p.x() + c * q[0] - s * q[1]), cy = g.y2idx(p.y() + s * q[0] + c * q[1]);
			const float f = g.getCell(cx, cy);
			if (f > 0.4f && f < 0.6f) continue;	 // not seen by the old map
			++n;
			bool free = true;
			for (int y = cy - m; free && y <= cy + m; ++y)
				for (int x = cx - m; x <= cx + m; ++x)
					if (g.getCell(x, y) < 0.6f)
					{
						free = false;
						break;
					}
			bad += free;
		}
	}
	return n ? double(bad) / n : 1.0;
}

void PoseGraphSlam::optimise()
{
	unoptimised_edges_ = 0;
	mrpt::containers::yaml params = mrpt::containers::yaml::Map();
	params["max_iterations"] = static_cast<size_t>(o_.optimizer_iterations);
	for (int round = 0; round < 5; ++round)
	{
		// Several calls: after its first rejected step MRPT 2.5's solver cannot refactor (every later
		// step reports a non-positive-definite matrix), so each call ends there; a new call starts fresh.
		mrpt::graphslam::TResultInfoSpaLevMarq info;
		double prev = std::numeric_limits<double>::infinity();
		for (int call = 0; call < 5; ++call)
		{
			mrpt::graphslam::optimize_graph_spa_levmarq(graph_, info, nullptr, params);
			if (!(info.final_total_sq_error < 0.999 * prev)) break;
			prev = info.final_total_sq_error;
		}
		++n_optim_;
		// Outliers: loop edges the optimised poses disagree with (a wrong match in a repetitive place).
		double worst = 0;
		auto worst_it = graph_.edges.end();
		size_t worst_idx = 0;
		for (size_t i = 0; i < loop_edges_.size(); ++i)
		{
			const auto [a, b] = loop_edges_[i];
			auto range = graph_.edges.equal_range({a, b});
			for (auto it = range.first; it != range.second; ++it)
			{
				const CPose2D e = (node(b) - node(a)) - it->second.getMeanVal();
				const double score = std::max(norm_xy(e) / o_.loop_outlier_trans,
											  std::abs(e.phi()) / mrpt::DEG2RAD(o_.loop_outlier_rot_deg));
				if (score > worst) worst = score, worst_it = it, worst_idx = i;
			}
		}
		if (worst <= 1.0 || worst_it == graph_.edges.end()) break;
		graph_.edges.erase(worst_it);
		loop_edges_.erase(loop_edges_.begin() + worst_idx);
		--n_loop_edges_;
	}
	local_dirty_ = true;
	grid_stale_ = true;
}

void PoseGraphSlam::render_keyframe(COccupancyGridMap2D& g, const Keyframe& kf, const CPose2D& pose) const
{
	render_scan(g, kf.ranges, kf.angle_min, kf.angle_inc, kf.range_min, kf.range_max, o_.resolution,
				o_.beam_gap_cells, {o_.laser_x, o_.laser_y, o_.laser_yaw}, pose);
}

void render_scan(COccupancyGridMap2D& g, const std::vector<float>& ranges, double angle_min, double angle_inc,
				 double range_min, double range_max, double resolution, double beam_gap_cells,
				 const LaserMount& laser, const CPose2D& pose)
{
	struct
	{
		const std::vector<float>& ranges;
		double angle_min, angle_inc, range_min, range_max;
	} kf{ranges, angle_min, angle_inc, range_min, range_max};
	const size_t n = kf.ranges.size();
	const ScanGeometry geo = ScanGeometry::derive(kf.angle_inc, kf.range_max, resolution, beam_gap_cells);
	// Beams at exact ROS angles (see slam_core.cpp): the grid's ray caster steps aperture / N.
	CObservation2DRangeScan s;
	s.resizeScan(n);
	s.rightToLeft = kf.angle_inc > 0;
	s.aperture = static_cast<float>(n * std::abs(kf.angle_inc));
	s.maxRange = static_cast<float>(kf.range_max);
	s.sensorPose = CPose3D(laser.x, laser.y, 0, laser.yaw + kf.angle_min + 0.5 * n * kf.angle_inc, 0, 0);
	const float clear = static_cast<float>(geo.insertion_range);
	for (size_t i = 0; i < n; ++i)
	{
		const float r = kf.ranges[i];
		const bool hit = is_hit(r, kf.range_min, kf.range_max);
		// A hit beyond the insertion range and a "no return" both clear up to it and mark nothing.
		const bool far = hit ? r >= clear : is_no_return(r, kf.range_max);
		s.setScanRange(i, far ? clear : (hit ? r : 0.f));
		s.setScanRangeValidity(i, hit || far);
	}
	g.insertionOptions.maxDistanceInsertion = clear;
	g.insertObservation(s, CPose3D(pose));
	fill_wall_gaps(g, kf.ranges.data(), n, kf.angle_min, kf.angle_inc, kf.range_min, kf.range_max, clear,
				   pose + CPose2D(laser.x, laser.y, laser.yaw));
}

std::unique_ptr<COccupancyGridMap2D> new_render_grid(double resolution, double extent)
{
	const float h = static_cast<float>(0.5 * extent);
	auto g = std::make_unique<COccupancyGridMap2D>(-h, h, -h, h, static_cast<float>(resolution));
	auto& io = g->insertionOptions;
	io.maxOccupancyUpdateCertainty = 0.65f;
	io.maxFreenessUpdateCertainty = 0;
	io.considerInvalidRangesAsFreeSpace = false;
	io.wideningBeamsWithDistance = false;
	io.decimation = 1;
	io.useMapAltitude = false;
	return g;
}

const COccupancyGridMap2D& PoseGraphSlam::grid()
{
	if (!grid_ || grid_stale_)
	{
		grid_ = new_render_grid(o_.resolution, o_.initial_extent);
		rendered_ = 0;
		grid_stale_ = false;
	}
	for (; rendered_ < kfs_.size(); ++rendered_) render_keyframe(*grid_, kfs_[rendered_], node(rendered_));
	return *grid_;
}

std::vector<std::array<double, 4>> PoseGraphSlam::trajectory() const
{
	std::vector<std::array<double, 4>> out;
	out.reserve(track_.size());
	for (const auto& t : track_)
	{
		const CPose2D p = node(t.kf) + t.rel;
		out.push_back({t.stamp, p.x(), p.y(), p.phi()});
	}
	return out;
}
}  // namespace offload_nav

