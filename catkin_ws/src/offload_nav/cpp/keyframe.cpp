// The back-ends' keyframes: see keyframe.hpp.
#include "keyframe.hpp"

#include <utility>

namespace offload_nav
{
Keyframe make_keyframe(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
					   double range_max, std::vector<Point2>&& pts, const std::vector<float>& spacing,
					   bool keep_points, double path, double reach)
{
	Keyframe kf;
	kf.ranges.assign(ranges, ranges + n);
	kf.angle_min = angle_min;
	kf.angle_inc = angle_inc;
	kf.range_min = range_min;
	kf.range_max = range_max;
	if (keep_points)
	{
		line_normals(pts, spacing, 3, kf.nrm, kf.nok);
		kf.pts = std::move(pts);
		kf.pts.shrink_to_fit();	// scan_points reserved one per beam: 11.5 kB at 1440 beams
	}
	kf.path = path;
	kf.reach = reach;
	return kf;
}

void render_keyframe(mrpt::maps::COccupancyGridMap2D& g, const Keyframe& kf, const BackendOptions& o,
					 const mrpt::poses::CPose2D& pose)
{
	render_scan(g, kf.ranges, kf.angle_min, kf.angle_inc, kf.range_min, kf.range_max, o.resolution,
				o.beam_gap_cells, o.laser, pose);
}
}  // namespace offload_nav
