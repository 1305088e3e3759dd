// offload_nav graph SLAM back-end: see graph_slam.hpp.
#include "graph_slam.hpp"

#include <mrpt/graphslam/levmarq.h>
#include <mrpt/poses/CPosePDFGaussianInf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <utility>

namespace offload_nav
{
using mrpt::maps::COccupancyGridMap2D;
using mrpt::maps::CSimplePointsMap;
using mrpt::poses::CPose2D;

PoseGraphSlam::PoseGraphSlam(GraphSlamOptions o) : o_(o)
{
	if (!(o_.resolution > 0)) throw std::invalid_argument("graph SLAM: resolution must be > 0");
	graph_.root = 0;
	configure_coarse_icp(icp_);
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
	auto pts = scan_points(ranges, n, angle_min, angle_inc, range_min, range_max, geo, o_.laser, n_hits, &spacing);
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
		const size_t k = kfs_.size();
		kfs_.push_back(make_keyframe(ranges, n, angle_min, angle_inc, range_min, range_max, std::move(pts), spacing,
									 true, path_, reach));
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
	for (size_t i = first; i <= last; ++i) render_keyframe(g, kfs_[i], o_, node(i));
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

const COccupancyGridMap2D& PoseGraphSlam::grid()
{
	if (!grid_ || grid_stale_)
	{
		grid_ = new_render_grid(o_.resolution, o_.initial_extent);
		rendered_ = 0;
		grid_stale_ = false;
	}
	for (; rendered_ < kfs_.size(); ++rendered_) render_keyframe(*grid_, kfs_[rendered_], o_, node(rendered_));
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

