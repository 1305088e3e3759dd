// The scan helpers: see scan_geometry.hpp.
#include "scan_geometry.hpp"

#include <mrpt/obs/CObservation2DRangeScan.h>
#include <mrpt/poses/CPose3D.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace offload_nav
{
using mrpt::maps::COccupancyGridMap2D;
using mrpt::obs::CObservation2DRangeScan;
using mrpt::poses::CPose2D;
using mrpt::poses::CPose3D;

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

void render_scan(COccupancyGridMap2D& g, const std::vector<float>& ranges, double angle_min, double angle_inc,
				 double range_min, double range_max, double resolution, double beam_gap_cells,
				 const LaserMount& laser, const CPose2D& pose)
{
	const size_t n = ranges.size();
	const ScanGeometry geo = ScanGeometry::derive(angle_inc, range_max, resolution, beam_gap_cells);
	// Beams at exact ROS angles: the grid's ray caster steps aperture / N from the sensor's yaw minus half
	// the aperture, so the aperture is N increments and the yaw points at the middle of the scan.
	CObservation2DRangeScan s;
	s.resizeScan(n);
	s.rightToLeft = angle_inc > 0;
	s.aperture = static_cast<float>(n * std::abs(angle_inc));
	s.maxRange = static_cast<float>(range_max);
	s.sensorPose = CPose3D(laser.x, laser.y, 0, laser.yaw + angle_min + 0.5 * n * angle_inc, 0, 0);
	const float clear = static_cast<float>(geo.insertion_range);
	for (size_t i = 0; i < n; ++i)
	{
		const float r = ranges[i];
		const bool hit = is_hit(r, range_min, range_max);
		// A hit beyond the insertion range and a "no return" both clear up to it and mark nothing.
		const bool far = hit ? r >= clear : is_no_return(r, range_max);
		s.setScanRange(i, far ? clear : (hit ? r : 0.f));
		s.setScanRangeValidity(i, hit || far);
	}
	g.insertionOptions.maxDistanceInsertion = clear;
	g.insertObservation(s, CPose3D(pose));
	fill_wall_gaps(g, ranges.data(), n, angle_min, angle_inc, range_min, range_max, clear,
				   pose + CPose2D(laser.x, laser.y, laser.yaw));
}
}  // namespace offload_nav
