// Correlative scan matching: see correlative.hpp.
#include "correlative.hpp"

#include <algorithm>
#include <cmath>

namespace offload_nav
{
LikelihoodGrid::LikelihoodGrid(const std::vector<Point2>& pts, double res_, double sigma_) : res(res_), sigma(sigma_)
{
	if (pts.empty()) return;
	float xmin = pts[0][0], xmax = xmin, ymin = pts[0][1], ymax = ymin;
	for (const auto& p : pts)
		xmin = std::min(xmin, p[0]), xmax = std::max(xmax, p[0]), ymin = std::min(ymin, p[1]),
		ymax = std::max(ymax, p[1]);
	const double margin = 3 * sigma + res;
	x0 = xmin - margin, y0 = ymin - margin;
	w = static_cast<int>(std::ceil((xmax - xmin + 2 * margin) / res)) + 1;
	h = static_cast<int>(std::ceil((ymax - ymin + 2 * margin) / res)) + 1;
	v.assign(size_t(w) * h, 0.f);
	// One stencil for all points (each snapped to its cell centre: half a cell of blur, which the
	// PL-ICP refinement after the search does not inherit).
	const int k = static_cast<int>(std::ceil(3 * sigma / res));
	std::vector<float> stencil;
	for (int y = -k; y <= k; ++y)
		for (int x = -k; x <= k; ++x)
			stencil.push_back(static_cast<float>(std::exp(-(x * x + y * y) * res * res / (2 * sigma * sigma))));
	for (const auto& p : pts)
	{
		const int cx = static_cast<int>((p[0] - x0) / res), cy = static_cast<int>((p[1] - y0) / res);
		const float* st = stencil.data();
		for (int y = cy - k; y <= cy + k; ++y)
		{
			if (y < 0 || y >= h)
			{
				st += 2 * k + 1;
				continue;
			}
			float* row = &v[size_t(y) * w];
			for (int x = cx - k; x <= cx + k; ++x, ++st)
				if (x >= 0 && x < w && *st > row[x]) row[x] = *st;
		}
	}
}

namespace
{
struct Hyp
{
	double score, x, y, phi;
};

// Best translations of the rotated scan over a square window, scored on g (one Hyp per cell).
void scan_window(const LikelihoodGrid& g, const std::vector<Point2>& scan, double phi, double cx, double cy,
				 double half, double step, std::vector<Hyp>& out)
{
	const double c = std::cos(phi), s = std::sin(phi);
	std::vector<Point2> rot(scan.size());
	for (size_t i = 0; i < scan.size(); ++i)
		rot[i] = {static_cast<float>(c * scan[i][0] - s * scan[i][1]),
				  static_cast<float>(s * scan[i][0] + c * scan[i][1])};
	const int n = static_cast<int>(std::round(half / step));
	const double inv = 1.0 / scan.size();
	for (int iy = -n; iy <= n; ++iy)
		for (int ix = -n; ix <= n; ++ix)
		{
			const double tx = cx + ix * step, ty = cy + iy * step;
			double sum = 0;
			for (const auto& p : rot) sum += g.at(tx + p[0], ty + p[1]);
			out.push_back({sum * inv, tx, ty, phi});
		}
}
}  // namespace

CorrelativeResult correlative_match(const LikelihoodGrid& coarse, const LikelihoodGrid& fine,
									const std::vector<Point2>& scan, const mrpt::poses::CPose2D& guess,
									const CorrelativeOptions& o)
{
	CorrelativeResult res;
	res.pose = guess;
	if (scan.empty() || coarse.v.empty() || fine.v.empty()) return res;
	// Angular step: the farthest point moves by about one coarse cell.
	// (The farthest points, 10 % of them, may move by more: the blur absorbs it.)
	std::vector<double> rr;
	rr.reserve(scan.size());
	for (const auto& p : scan) rr.push_back(std::hypot(double(p[0]), double(p[1])));
	std::nth_element(rr.begin(), rr.begin() + (rr.size() * 9) / 10, rr.end());
	const double rmax = rr[(rr.size() * 9) / 10];
	const double dphi_c = std::clamp(o.coarse_res / std::max(rmax, 1e-3), mrpt::DEG2RAD(0.25), mrpt::DEG2RAD(3.0));
	const double dphi_f = std::clamp(o.fine_res / std::max(rmax, 1e-3), mrpt::DEG2RAD(0.05), dphi_c / 2);

	// The coarse pass scores an even subsample: its blurred grid needs no more points to rank poses.
	std::vector<Point2> sub;
	const size_t stride = std::max<size_t>(1, scan.size() / std::max(1, o.coarse_points));
	for (size_t i = 0; i < scan.size(); i += stride) sub.push_back(scan[i]);
	std::vector<Hyp> all;
	const int na = static_cast<int>(std::ceil(o.window_phi / dphi_c));
	for (int a = -na; a <= na; ++a)
		scan_window(coarse, sub, guess.phi() + a * dphi_c, guess.x(), guess.y(), o.window_xy, o.coarse_res, all);
	std::sort(all.begin(), all.end(), [](const Hyp& a, const Hyp& b) { return a.score > b.score; });
	// Coarse maxima at distinct places.
	std::vector<Hyp> seeds;
	for (const auto& h : all)
	{
		if (static_cast<int>(seeds.size()) >= o.candidates) break;
		bool dup = false;
		for (const auto& s : seeds)
			if (std::hypot(h.x - s.x, h.y - s.y) < 1.5 * o.coarse_res && std::abs(h.phi - s.phi) < 1.5 * dphi_c)
				dup = true;
		if (!dup) seeds.push_back(h);
	}
	// Each seed refined on the fine grid around it.
	std::vector<Hyp> refined;
	for (const auto& s : seeds)
	{
		std::vector<Hyp> local;
		const int nf = static_cast<int>(std::ceil(dphi_c / dphi_f));
		for (int a = -nf; a <= nf; ++a)
			scan_window(fine, scan, s.phi + a * dphi_f, s.x, s.y, o.coarse_res, o.fine_res, local);
		refined.push_back(*std::max_element(local.begin(), local.end(),
											[](const Hyp& a, const Hyp& b) { return a.score < b.score; }));
	}
	std::sort(refined.begin(), refined.end(), [](const Hyp& a, const Hyp& b) { return a.score > b.score; });
	const Hyp& best = refined.front();
	res.pose = mrpt::poses::CPose2D(best.x, best.y, best.phi);
	res.score = best.score;
	for (size_t i = 1; i < refined.size(); ++i)
		if (std::hypot(refined[i].x - best.x, refined[i].y - best.y) > o.distinct_dist)
		{
			res.runner_up = refined[i].score;
			break;
		}
	res.ambiguous = res.runner_up > o.ambiguity * res.score;
	return res;
}
}  // namespace offload_nav
