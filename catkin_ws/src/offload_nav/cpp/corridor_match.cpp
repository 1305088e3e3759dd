// offload_nav._slam_core: GridSlam's corridor matching: scans matched only along the directions they constrain.
#include "slam_core.hpp"

void GridSlam::overlap_filter(const CPose2D& robot, const float* ranges, size_t n, double angle_min,
					double angle_inc, std::vector<uint8_t>& match) const
{
	const COccupancyGridMap2D& g = best_grid();
	const auto& raw = g.getRawMap();
	const int sx = static_cast<int>(g.getSizeX()), sy = static_cast<int>(g.getSizeY());
	const CPose2D laser = robot + CPose2D(opts_.laser_x, opts_.laser_y, opts_.laser_yaw);
	const int k = std::max(1, static_cast<int>(std::ceil(overlap_radius_ / g.getResolution())));
	const double c0 = std::cos(laser.phi()), s0 = std::sin(laser.phi());
	for (size_t i = 0; i < n; ++i)
	{
		if (!match[i]) continue;
		const double a = angle_min + i * angle_inc, r = ranges[i];
		const double lx = r * std::cos(a), ly = r * std::sin(a);
		const int cx = g.x2idx(laser.x() + c0 * lx - s0 * ly);
		const int cy = g.y2idx(laser.y() + s0 * lx + c0 * ly);
		bool near = false;
		for (int y = std::max(0, cy - k); !near && y <= std::min(sy - 1, cy + k); ++y)
			for (int x = std::max(0, cx - k); x <= std::min(sx - 1, cx + k); ++x)
				if (raw[size_t(y) * sx + x] < 0)  // log-odds of FREE < 0: more likely occupied
				{
					near = true;
					break;
				}
		match[i] = near;
	}
}

void GridSlam::weakest_direction(const float* ranges, const std::vector<uint8_t>& hit,
							  const std::vector<uint8_t>& match, size_t n, double angle_min,
							  double angle_inc, double& lambda_min, double& vx, double& vy, Normals& out)
{
	constexpr int kHalf = 4;
	const bool full_turn = n * std::abs(angle_inc) > kTwoPi - 1.5 * std::abs(angle_inc);
	out.px.assign(n, 0);
	out.py.assign(n, 0);
	out.nx.assign(n, 0);
	out.ny.assign(n, 0);
	out.ok.assign(n, 0);
	auto& px = out.px;
	auto& py = out.py;
	for (size_t i = 0; i < n; ++i)
		if (hit[i])
		{
			const double a = angle_min + i * angle_inc;
			px[i] = ranges[i] * std::cos(a);
			py[i] = ranges[i] * std::sin(a);
		}
	double A = 0, B = 0, C = 0;	 // sum of n n^T = [[A, B], [B, C]]
	const long N = static_cast<long>(n);
	for (long i = 0; i < N; ++i)
	{
		if (!match[i]) continue;
		double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
		int m = 0;
		for (long k = -kHalf; k <= kHalf; ++k)
		{
			long j = i + k;
			if (full_turn) j = (j + N) % N;
			else if (j < 0 || j >= N)
				continue;
			if (!hit[j]) continue;
			// Same surface only: neighbours no farther than ~15 cm per beam step.
			if (std::hypot(px[j] - px[i], py[j] - py[i]) > 0.15 * (std::abs(k) + 1)) continue;
			sx += px[j], sy += py[j], sxx += px[j] * px[j], sxy += px[j] * py[j], syy += py[j] * py[j];
			++m;
		}
		if (m < kHalf + 1) continue;
		const double mx = sx / m, my = sy / m;
		const double cxx = sxx / m - mx * mx, cxy = sxy / m - mx * my, cyy = syy / m - my * my;
		const double tr = 0.5 * (cxx + cyy), det = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
		const double l0 = tr - det, l1 = tr + det;
		if (!(l1 > 0) || l0 > 0.05 * l1) continue;	// not a line (corner, clutter, noise)
		// Normal = eigenvector of the smallest eigenvalue.
		double nx = cxy, ny = l0 - cxx;
		if (std::abs(cxy) < 1e-12) nx = (cxx < cyy) ? 1 : 0, ny = (cxx < cyy) ? 0 : 1;
		const double nn = std::hypot(nx, ny);
		if (!(nn > 0)) continue;
		nx /= nn, ny /= nn;
		out.nx[i] = nx, out.ny[i] = ny, out.ok[i] = 1;
		A += nx * nx, B += nx * ny, C += ny * ny;
	}
	const double tr = 0.5 * (A + C), det = std::sqrt(0.25 * (A - C) * (A - C) + B * B);
	lambda_min = tr - det;
	if (std::abs(B) > 1e-12) vx = lambda_min - C, vy = B;
	else vx = (A < C) ? 1 : 0, vy = (A < C) ? 0 : 1;
	const double vn = std::hypot(vx, vy);
	if (vn > 0) vx /= vn, vy /= vn;
}

CPose2D GridSlam::constrained_match(const CPose2D& prior, double ux, double uy, const Normals& nm,
						  const std::vector<uint8_t>& match) const
{
	const COccupancyGridMap2D& g = best_grid();
	const auto& raw = g.getRawMap();
	const int sx = static_cast<int>(g.getSizeX()), sy = static_cast<int>(g.getSizeY());
	const double res = g.getResolution(), x0 = g.getXMin(), y0 = g.getYMin();
	// ICP back-end: exact map points (KD-tree); RBPF: occupied cell centres of the best grid.
	mrpt::maps::CPointsMap::Ptr ref_pts;
	if (icp_) ref_pts = icp_->getCurrentlyBuiltMetricMap()->mapByClass<mrpt::maps::CPointsMap>();
	if (ref_pts && ref_pts->empty()) return CPose2D();
	// Points and normals in the robot frame.
	const double cl = std::cos(opts_.laser_yaw), sl = std::sin(opts_.laser_yaw);
	std::vector<std::array<double, 4>> pts;	 // x, y, nx, ny
	for (size_t i = 0; i < match.size(); ++i)
		if (match[i] && nm.ok[i])
			pts.push_back({opts_.laser_x + cl * nm.px[i] - sl * nm.py[i],
						   opts_.laser_y + sl * nm.px[i] + cl * nm.py[i], cl * nm.nx[i] - sl * nm.ny[i],
						   sl * nm.nx[i] + cl * nm.ny[i]});
	if (pts.size() < 10) return CPose2D();

	double s = 0, phi = 0;	// unknowns: shift along u (robot frame at the prior), heading change
	const double ux_m = std::cos(prior.phi()) * ux - std::sin(prior.phi()) * uy;
	const double uy_m = std::sin(prior.phi()) * ux + std::cos(prior.phi()) * uy;
	double thr = std::max(overlap_radius_, 2 * res);
	size_t used = 0;
	for (int it = 0; it < 30; ++it)
	{
		const double th = prior.phi() + phi, c = std::cos(th), sn = std::sin(th);
		const double tx = prior.x() + s * ux_m, ty = prior.y() + s * uy_m;
		const int k = static_cast<int>(std::ceil(thr / res));
		double H00 = 0, H01 = 0, H11 = 0, b0 = 0, b1 = 0;
		used = 0;
		for (const auto& p : pts)
		{
			const double wx = tx + c * p[0] - sn * p[1], wy = ty + sn * p[0] + c * p[1];
			double best = thr * thr, qx = 0, qy = 0;
			if (ref_pts)
			{
				float fx, fy, d2;
				ref_pts->kdTreeClosestPoint2D(static_cast<float>(wx), static_cast<float>(wy), fx, fy, d2);
				if (d2 < best) best = d2, qx = fx, qy = fy;
			}
			else
			{
				const int cx = g.x2idx(wx), cy = g.y2idx(wy);
				for (int y = std::max(0, cy - k); y <= std::min(sy - 1, cy + k); ++y)
					for (int x = std::max(0, cx - k); x <= std::min(sx - 1, cx + k); ++x)
						if (raw[size_t(y) * sx + x] < 0)
						{
							const double ex = x0 + (x + 0.5) * res - wx, ey = y0 + (y + 0.5) * res - wy;
							const double d2 = ex * ex + ey * ey;
							if (d2 < best) best = d2, qx = wx + ex, qy = wy + ey;
						}
				if (best < thr * thr)
				{
					// Sub-cell target: centroid of the occupied cells around the nearest one, which
					// follows a wall better than a single cell centre of its staircase.
					const int bx = g.x2idx(qx), by = g.y2idx(qy);
					double mx = 0, my = 0;
					int m = 0;
					for (int y = std::max(0, by - 1); y <= std::min(sy - 1, by + 1); ++y)
						for (int x = std::max(0, bx - 1); x <= std::min(sx - 1, bx + 1); ++x)
							if (raw[size_t(y) * sx + x] < 0)
								mx += x0 + (x + 0.5) * res, my += y0 + (y + 0.5) * res, ++m;
					qx = mx / m, qy = my / m;
				}
			}
			if (best >= thr * thr) continue;
			const double nx = c * p[2] - sn * p[3], ny = sn * p[2] + c * p[3];	// map-frame normal
			const double r = nx * (wx - qx) + ny * (wy - qy);
			const double j0 = nx * ux_m + ny * uy_m;
			const double j1 = nx * (-sn * p[0] - c * p[1]) + ny * (c * p[0] - sn * p[1]);
			H00 += j0 * j0, H01 += j0 * j1, H11 += j1 * j1, b0 += j0 * r, b1 += j1 * r;
			++used;
		}
		if (used < 10) return CPose2D();
		const double det = H00 * H11 - H01 * H01;
		if (!(std::abs(det) > 1e-9)) return CPose2D();
		const double ds = -(H11 * b0 - H01 * b1) / det, dphi = -(H00 * b1 - H01 * b0) / det;
		s += ds, phi += dphi;
		if (std::abs(s) > 0.5 || std::abs(phi) > 0.3) return CPose2D();  // diverged: keep odometry
		if (std::abs(ds) < 1e-4 && std::abs(dphi) < 1e-5)
		{
			if (thr <= 2 * res + 1e-9) break;
			thr = std::max(2 * res, 0.5 * thr);	 // coarse to fine
		}
	}
	if (used < 0.5 * pts.size()) return CPose2D();
	const CPose2D result(prior.x() + s * ux_m, prior.y() + s * uy_m, prior.phi() + phi);
	return result - prior;
}
