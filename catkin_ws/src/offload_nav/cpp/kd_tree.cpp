// offload_nav 2D KD-tree: see kd_tree.hpp. Each step below is nanoflann 1.4's (KDTreeBaseClass::
// divideTree, middleSplit_, computeMinMax, planeSplit; KDTreeSingleIndexAdaptor::computeBoundingBox,
// findNeighbors, searchLevel; L2_Simple_Adaptor), in its order and float arithmetic.
#include "kd_tree.hpp"

#include <algorithm>
#include <numeric>
#include <utility>

namespace offload_nav
{
void KdTree2::build(const std::vector<Point>& pts)
{
	pts_.resize(pts.size());
	for (size_t k = 0; k < pts.size(); ++k) pts_[k] = {{pts[k][0], pts[k][1]}, static_cast<uint32_t>(k)};
	nodes_.clear();
	root_ = -1;
	if (pts_.empty()) return;
	nodes_.reserve(2 * (pts_.size() / kLeafMaxSize) + 1);
	for (int i = 0; i < 2; ++i) root_box_[i].low = root_box_[i].high = pts_[0].xy[i];
	for (size_t k = 1; k < pts_.size(); ++k)
		for (int i = 0; i < 2; ++i)
		{
			if (pts_[k].xy[i] < root_box_[i].low) root_box_[i].low = pts_[k].xy[i];
			if (pts_[k].xy[i] > root_box_[i].high) root_box_[i].high = pts_[k].xy[i];
		}
	root_ = divide(0, pts_.size(), root_box_);
}

int32_t KdTree2::divide(size_t left, size_t right, Box& box)
{
	const int32_t id = static_cast<int32_t>(nodes_.size());
	nodes_.emplace_back();
	if (right - left <= kLeafMaxSize)
	{
		nodes_[id].left = static_cast<uint32_t>(left);
		nodes_[id].right = static_cast<uint32_t>(right);
		if (left < pts_.size())
			for (int i = 0; i < 2; ++i) box[i].low = box[i].high = pts_[left].xy[i];
		for (size_t k = left + 1; k < right; ++k)
			for (int i = 0; i < 2; ++i)
			{
				if (box[i].low > pts_[k].xy[i]) box[i].low = pts_[k].xy[i];
				if (box[i].high < pts_[k].xy[i]) box[i].high = pts_[k].xy[i];
			}
		return id;
	}
	size_t idx;
	int cutfeat;
	float cutval;
	middle_split(left, right - left, idx, cutfeat, cutval, box);
	nodes_[id].divfeat = cutfeat;
	Box left_box(box);
	left_box[cutfeat].high = cutval;
	const int32_t child1 = divide(left, left + idx, left_box);
	Box right_box(box);
	right_box[cutfeat].low = cutval;
	const int32_t child2 = divide(left + idx, right, right_box);
	Node& node = nodes_[id];  // (the recursion grew nodes_)
	node.child1 = child1, node.child2 = child2;
	node.divlow = left_box[cutfeat].high;
	node.divhigh = right_box[cutfeat].low;
	for (int i = 0; i < 2; ++i)
	{
		box[i].low = std::min(left_box[i].low, right_box[i].low);
		box[i].high = std::max(left_box[i].high, right_box[i].high);
	}
	return id;
}

void KdTree2::middle_split(size_t ind, size_t count, size_t& index, int& cutfeat, float& cutval, const Box& box)
{
	const auto eps = static_cast<float>(0.00001);
	float max_span = box[0].high - box[0].low;
	if (box[1].high - box[1].low > max_span) max_span = box[1].high - box[1].low;
	float max_spread = -1;
	cutfeat = 0;
	float lo[2], hi[2];
	bool have[2] = {false, false};
	for (int i = 0; i < 2; ++i)
	{
		const float span = box[i].high - box[i].low;
		if (span > (1 - eps) * max_span)
		{
			min_max(ind, count, i, lo[i], hi[i]);
			have[i] = true;
			const float spread = hi[i] - lo[i];
			if (spread > max_spread)
			{
				cutfeat = i;
				max_spread = spread;
			}
		}
	}
	// split in the middle, clamped to the points (nanoflann takes the min and max once more: the same)
	const float split_val = (box[cutfeat].low + box[cutfeat].high) / 2;
	if (!have[cutfeat]) min_max(ind, count, cutfeat, lo[cutfeat], hi[cutfeat]);
	if (split_val < lo[cutfeat])
		cutval = lo[cutfeat];
	else if (split_val > hi[cutfeat])
		cutval = hi[cutfeat];
	else
		cutval = split_val;
	size_t lim1, lim2;
	plane_split(ind, count, cutfeat, cutval, lim1, lim2);
	if (lim1 > count / 2)
		index = lim1;
	else if (lim2 < count / 2)
		index = lim2;
	else
		index = count / 2;
}

void KdTree2::min_max(size_t ind, size_t count, int dim, float& lo, float& hi) const
{
	lo = hi = pts_[ind].xy[dim];
	for (size_t i = 1; i < count; ++i)
	{
		const float v = pts_[ind + i].xy[dim];
		if (v < lo) lo = v;
		if (v > hi) hi = v;
	}
}

void KdTree2::swap(size_t a, size_t b)
{
	std::swap(pts_[a], pts_[b]);
}

void KdTree2::plane_split(size_t ind, size_t count, int cutfeat, float cutval, size_t& lim1, size_t& lim2)
{
	auto at = [&](size_t i) { return pts_[ind + i].xy[cutfeat]; };
	// below cutval to the front ...
	size_t left = 0, right = count - 1;
	for (;;)
	{
		while (left <= right && at(left) < cutval) ++left;
		while (right && left <= right && at(right) >= cutval) --right;
		if (left > right || !right) break;
		swap(ind + left, ind + right);
		++left;
		--right;
	}
	lim1 = left;
	// ... then those equal to it
	right = count - 1;
	for (;;)
	{
		while (left <= right && at(left) <= cutval) ++left;
		while (right && left <= right && at(right) > cutval) --right;
		if (left > right || !right) break;
		swap(ind + left, ind + right);
		++left;
		--right;
	}
	lim2 = left;
}

bool KdTree2::nearest(float x, float y, float max_d2, size_t& index, float& d2) const
{
	if (nodes_.empty()) return false;
	const float q[2] = {x, y};
	std::array<float, 2> dists{0.0f, 0.0f};
	float distsq = 0.0f;
	for (int i = 0; i < 2; ++i)
	{
		if (q[i] < root_box_[i].low)
		{
			dists[i] = (q[i] - root_box_[i].low) * (q[i] - root_box_[i].low);
			distsq += dists[i];
		}
		if (q[i] > root_box_[i].high)
		{
			dists[i] = (q[i] - root_box_[i].high) * (q[i] - root_box_[i].high);
			distsq += dists[i];
		}
	}
	float worst = max_d2;
	uint32_t best = 0;
	bool found = false;
	search(root_, q, distsq, dists, worst, best, found);
	if (!found) return false;
	index = best, d2 = worst;
	return true;
}

void KdTree2::search(int32_t id, const float* q, float mindistsq, std::array<float, 2>& dists, float& worst,
					 uint32_t& best, bool& found) const
{
	const Node& node = nodes_[id];
	if (node.child1 < 0 && node.child2 < 0)
	{
		// nanoflann compares with the worst distance at the leaf's start, then the result set with its own
		const float worst_at_entry = worst;
		for (uint32_t i = node.left; i < node.right; ++i)
		{
			float dist = 0.0f;
			const float dx = q[0] - pts_[i].xy[0];
			dist += dx * dx;
			const float dy = q[1] - pts_[i].xy[1];
			dist += dy * dy;
			if (dist < worst_at_entry && dist < worst) worst = dist, best = pts_[i].index, found = true;
		}
		return;
	}
	const int idx = node.divfeat;
	const float val = q[idx];
	const float diff1 = val - node.divlow, diff2 = val - node.divhigh;
	int32_t best_child, other_child;
	float cut_dist;
	if ((diff1 + diff2) < 0)
	{
		best_child = node.child1, other_child = node.child2;
		cut_dist = (val - node.divhigh) * (val - node.divhigh);
	}
	else
	{
		best_child = node.child2, other_child = node.child1;
		cut_dist = (val - node.divlow) * (val - node.divlow);
	}
	search(best_child, q, mindistsq, dists, worst, best, found);
	const float dst = dists[idx];
	mindistsq = mindistsq + cut_dist - dst;
	dists[idx] = cut_dist;
	if (mindistsq <= worst)	 // nanoflann's mindistsq * epsError with eps 0: times 1.0f, the same
		search(other_child, q, mindistsq, dists, worst, best, found);
	dists[idx] = dst;
}
}  // namespace offload_nav
