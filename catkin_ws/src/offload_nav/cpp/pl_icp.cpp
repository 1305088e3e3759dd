// Point-to-line ICP: see pl_icp.hpp.
#include "pl_icp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace offload_nav
{
void line_normals(const std::vector<Point2>& pts, const std::vector<float>& spacing, int half,
				  std::vector<Point2>& normals, std::vector<uint8_t>& ok)
{
	const long n = static_cast<long>(pts.size());
	normals.assign(n, Point2{0, 0});
	ok.assign(n, 0);
	for (long i = 0; i < n; ++i)
	{
		double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
		int m = 0;
		for (long j = std::max(0L, i - half); j <= std::min(n - 1, i + half); ++j)
		{
			// Same surface: no farther than a few expected point spacings per step.
			const double gate = 3.0 * std::max(spacing[i], spacing[j]) * (std::abs(j - i) + 1);
			if (std::hypot(pts[j][0] - pts[i][0], pts[j][1] - pts[i][1]) > gate) continue;
			sx += pts[j][0], sy += pts[j][1];
			sxx += double(pts[j][0]) * pts[j][0], sxy += double(pts[j][0]) * pts[j][1],
				syy += double(pts[j][1]) * pts[j][1];
			++m;
		}
		if (m < 3) continue;
		const double mx = sx / m, my = sy / m;
		const double cxx = sxx / m - mx * mx, cxy = sxy / m - mx * my, cyy = syy / m - my * my;
		const double tr = 0.5 * (cxx + cyy), det = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
		const double l0 = tr - det, l1 = tr + det;
		if (!(l1 > 0) || l0 > 0.1 * l1) continue;  // not a line
		double nx = cxy, ny = l0 - cxx;
		if (std::abs(cxy) < 1e-12) nx = (cxx < cyy) ? 1 : 0, ny = (cxx < cyy) ? 0 : 1;
		const double nn = std::hypot(nx, ny);
		if (!(nn > 0)) continue;
		normals[i] = {static_cast<float>(nx / nn), static_cast<float>(ny / nn)};
		ok[i] = 1;
	}
}

void NormalCloud::clear()
{
	xy.clear();
	normals.clear();
	ok.clear();
	finish();
}

const mrpt::maps::CSimplePointsMap& NormalCloud::points_map() const
{
	if (!map_)
	{
		map_ = std::make_unique<mrpt::maps::CSimplePointsMap>();
		map_->reserve(xy.size());
		for (const auto& p : xy) map_->insertPointFast(p[0], p[1], 0);
		map_->mark_as_modified();
	}
	return *map_;
}

namespace
{
// The float just above a double bound: every float distance below the bound is below it.
float above(double bound) { return std::nextafter(static_cast<float>(bound), std::numeric_limits<float>::infinity()); }

// One scan point's last search: where it was (as the float query), its bound and what it found. Near
// convergence a step moves a point by less than its float's spacing, so it asks the same query again,
// and the bound only shrinks (unless min_pair_dist > max_pair_dist): the nearest point below the old
// bound is then the one below the new (the search is exact, ties are found in the same visiting
// order), if it lies below the new bound at all.
struct LastQuery
{
	float x = 0, y = 0, bound = 0;
	bool asked = false, found = false;
	size_t index = 0;
	float d2 = 0;
};

bool nearest_again(const NormalCloud& ref, LastQuery& last, float x, float y, float bound, size_t& index, float& d2)
{
	if (!(last.asked && last.x == x && last.y == y && bound <= last.bound))
	{
		last.asked = true, last.x = x, last.y = y, last.bound = bound;
		last.found = ref.nearest(x, y, bound, last.index, last.d2);
	}
	if (!last.found || !(last.d2 < bound)) return false;
	index = last.index, d2 = last.d2;
	return true;
}
}  // namespace

bool NormalCloud::nearest(float x, float y, float max_d2, size_t& index, float& d2) const
{
	if (xy.empty()) return false;
	if (!tree_)
	{
		tree_ = std::make_unique<KdTree2>();
		tree_->build(xy);
	}
	return tree_->nearest(x, y, max_d2, index, d2);
}

void NormalCloud::add(const std::vector<Point2>& pts, const std::vector<Point2>& nrm, const std::vector<uint8_t>& valid,
					  const mrpt::poses::CPose2D& pose)
{
	const double c = std::cos(pose.phi()), s = std::sin(pose.phi());
	for (size_t i = 0; i < pts.size(); ++i)
	{
		const auto& p = pts[i];
		xy.push_back({static_cast<float>(pose.x() + c * p[0] - s * p[1]),
					  static_cast<float>(pose.y() + s * p[0] + c * p[1])});
		normals.push_back({static_cast<float>(c * nrm[i][0] - s * nrm[i][1]),
						   static_cast<float>(s * nrm[i][0] + c * nrm[i][1])});
		ok.push_back(valid[i]);
	}
}

PlIcpResult pl_icp(const NormalCloud& ref, const std::vector<Point2>& scan, const mrpt::poses::CPose2D& start,
				   const mrpt::poses::CPose2D& prior, const PlIcpOptions& o)
{
	PlIcpResult res;
	res.pose = start;
	if (ref.size() < 3 || scan.size() < 3) return res;
	double x = start.x(), y = start.y(), th = start.phi();
	double thr = o.max_pair_dist;
	const double wpx = o.prior_std_xy > 0 ? 1.0 / (o.prior_std_xy * o.prior_std_xy) : 0;
	const double wpp = o.prior_std_phi > 0 ? 1.0 / (o.prior_std_phi * o.prior_std_phi) : 0;
	mrpt::math::CMatrixDouble33 H;
	std::vector<LastQuery> last(scan.size());  // each scan point's last search (nearest_again)
	for (int it = 0; it < o.max_iterations; ++it)
	{
		const double c = std::cos(th), s = std::sin(th);
		H.setZero();
		double b[3] = {0, 0, 0};
		size_t used = 0;
		const float bound = above(thr * thr);
		for (size_t i = 0; i < scan.size(); ++i)
		{
			const auto& p = scan[i];
			const double wx = x + c * p[0] - s * p[1], wy = y + s * p[0] + c * p[1];
			float d2;
			size_t j;
			// the bound one float above thr^2: the test below decides, as it did on the nearest point
			if (!nearest_again(ref, last[i], static_cast<float>(wx), static_cast<float>(wy), bound, j, d2)) continue;
			if (!(d2 < thr * thr) || !ref.ok[j]) continue;
			const float qx = ref.xy[j][0], qy = ref.xy[j][1];
			const double nx = ref.normals[j][0], ny = ref.normals[j][1];
			const double r = nx * (wx - qx) + ny * (wy - qy);
			const double J[3] = {nx, ny, nx * (-s * p[0] - c * p[1]) + ny * (c * p[0] - s * p[1])};
			const double w = std::abs(r) <= o.huber ? 1.0 : o.huber / std::abs(r);
			for (int a = 0; a < 3; ++a)
			{
				b[a] += w * J[a] * r;
				for (int k = 0; k < 3; ++k) H(a, k) += w * J[a] * J[k];
			}
			++used;
		}
		res.paired = used;
		if (used < 3) return res;
		// Line residuals have std ~ huber: in those units the prior weighs against the points.
		const double wr = 1.0 / (o.huber * o.huber);
		mrpt::math::CMatrixDouble33 A;
		for (int a = 0; a < 3; ++a)
			for (int k = 0; k < 3; ++k) A(a, k) = H(a, k) * wr;
		for (double& v : b) v *= wr;
		A(0, 0) += wpx, A(1, 1) += wpx, A(2, 2) += wpp;
		b[0] += wpx * (x - prior.x()), b[1] += wpx * (y - prior.y());
		b[2] += wpp * mrpt::math::wrapToPi(th - prior.phi());
		// Tiny damping: a scan that constrains some direction not at all (and no prior) stays put there.
		const double damp = 1e-6 * (A(0, 0) + A(1, 1) + A(2, 2) + 1e-9);
		for (int a = 0; a < 3; ++a) A(a, a) += damp;
		const auto inv = A.inverse_LLt();
		const double dx = -(inv(0, 0) * b[0] + inv(0, 1) * b[1] + inv(0, 2) * b[2]);
		const double dy = -(inv(1, 0) * b[0] + inv(1, 1) * b[1] + inv(1, 2) * b[2]);
		const double dth = -(inv(2, 0) * b[0] + inv(2, 1) * b[1] + inv(2, 2) * b[2]);
		if (!std::isfinite(dx) || !std::isfinite(dy) || !std::isfinite(dth)) return res;
		x += dx, y += dy, th = mrpt::math::wrapToPi(th + dth);
		if (std::abs(dx) < 1e-5 && std::abs(dy) < 1e-5 && std::abs(dth) < 1e-6)
		{
			if (thr <= o.min_pair_dist + 1e-9)
			{
				res.converged = true;
				break;
			}
			thr = std::max(o.min_pair_dist, 0.5 * thr);	 // coarse to fine
		}
	}
	// Goodness: share of the scan's points with a map point within the final pairing distance.
	const double c = std::cos(th), s = std::sin(th);
	size_t near = 0;
	const double bound = o.min_pair_dist * o.min_pair_dist;
	for (size_t i = 0; i < scan.size(); ++i)
	{
		const auto& p = scan[i];
		float d2;
		size_t j;
		near += nearest_again(ref, last[i], static_cast<float>(x + c * p[0] - s * p[1]),
							  static_cast<float>(y + s * p[0] + c * p[1]), above(bound), j, d2) && d2 < bound;
	}
	res.goodness = double(near) / scan.size();
	res.pose = mrpt::poses::CPose2D(x, y, th);
	for (int a = 0; a < 3; ++a)
		for (int k = 0; k < 3; ++k) res.hessian(a, k) = H(a, k) / (o.huber * o.huber);
	return res;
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
}  // namespace offload_nav
