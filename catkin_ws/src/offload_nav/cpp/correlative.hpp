// Correlative scan matching (Olson, "Real-time correlative scan matching", ICRA 2009): an exhaustive
// search over a window of poses that scores a scan against a likelihood grid of a reference cloud.
// It finds a loop closure from a guess metres and degrees off, where ICP, which needs a guess within
// its pairing distance, does not; graph_slam.cpp refines its answer with PL-ICP.
#pragma once

#include <mrpt/poses/CPose2D.h>

#include <vector>

#include "pl_icp.hpp"

namespace offload_nav
{
// exp(-d^2 / (2 sigma^2)) of the distance d to the nearest reference point, on a grid.
struct LikelihoodGrid
{
	double res = 0, x0 = 0, y0 = 0, sigma = 0;
	int w = 0, h = 0;
	std::vector<float> v;
	LikelihoodGrid(const std::vector<Point2>& pts, double res, double sigma);
	float at(double x, double y) const
	{
		const int cx = static_cast<int>((x - x0) / res), cy = static_cast<int>((y - y0) / res);
		return (x < x0 || y < y0 || cx >= w || cy >= h) ? 0.f : v[size_t(cy) * w + cx];
	}
};

struct CorrelativeOptions
{
	double window_xy = 2.0;	  // search +- this around the guess (m)
	double window_phi = 0.2;  // ... and +- this (rad)
	double coarse_res = 0.25, coarse_sigma = 0.25;	// blurred first pass
	double fine_res = 0.05, fine_sigma = 0.08;		// second pass around the best coarse poses
	int candidates = 6;								// coarse maxima refined
	int coarse_points = 150;						// scan points scored in the coarse pass (subsampled)
	// A second maximum this far (m) from the best that scores within `ambiguity` of it makes the
	// match ambiguous (a corridor, a row of doors): refused.
	double distinct_dist = 0.6;
	double ambiguity = 0.9;
};

struct CorrelativeResult
{
	mrpt::poses::CPose2D pose;
	double score = 0;		// mean fine likelihood of the scan's points at the pose, [0, 1]
	double runner_up = 0;	// best fine score of a distinct pose
	bool ambiguous = false;
};

// Pose of `scan` (its own frame) in the frame of `ref`.
CorrelativeResult correlative_match(const LikelihoodGrid& coarse, const LikelihoodGrid& fine,
									const std::vector<Point2>& scan, const mrpt::poses::CPose2D& guess,
									const CorrelativeOptions& o);
}  // namespace offload_nav
