// offload_nav._slam_core: GridSlam's grid export (occupancy probabilities) and entropy.
#include "slam_core.hpp"

GridSlam::GridSnapshot GridSlam::snapshot(bool with_data) const
{
	std::lock_guard<std::mutex> lk(mtx_);
	const COccupancyGridMap2D& g = best_grid();
	GridSnapshot s;
	s.resolution = g.getResolution();
	s.x_min = g.getXMin();
	s.y_min = g.getYMin();
	s.width = g.getSizeX();
	s.height = g.getSizeY();
	if (!with_data) return s;
	const auto& raw = g.getRawMap();
	const size_t nc = size_t(s.width) * s.height;
	if (raw.size() < nc) throw std::runtime_error("grid raw map smaller than its size");
	s.prob.resize(nc);
	s.known.resize(nc);
	using cell_t = COccupancyGridMap2D::cellType;
	if constexpr (sizeof(cell_t) == 1)
	{
		static const OccLut lut;
		for (size_t i = 0; i < nc; ++i)
		{
			const auto c = raw[i];
			s.prob[i] = lut.p[static_cast<uint8_t>(c)];
			s.known[i] = c != 0;
		}
	}
	else
	{
		for (size_t i = 0; i < nc; ++i)
		{
			s.prob[i] = occupancy_of(raw[i]);
			s.known[i] = raw[i] != 0;
		}
	}
	return s;
}

std::vector<int8_t> GridSlam::percent(GridSnapshot& s) const
{
	std::lock_guard<std::mutex> lk(mtx_);
	const COccupancyGridMap2D& g = best_grid();
	s.resolution = g.getResolution();
	s.x_min = g.getXMin();
	s.y_min = g.getYMin();
	s.width = g.getSizeX();
	s.height = g.getSizeY();
	const auto& raw = g.getRawMap();
	const size_t nc = size_t(s.width) * s.height;
	if (raw.size() < nc) throw std::runtime_error("grid raw map smaller than its size");
	std::vector<int8_t> out(nc);
	// what to_ros_occupancy computes from the float32 probability: rint(p * 100), -1 where unknown
	auto pct = [](float p) { return static_cast<int8_t>(std::nearbyint(p * 100.0f)); };
	using cell_t = COccupancyGridMap2D::cellType;
	if constexpr (sizeof(cell_t) == 1)
	{
		static const std::array<int8_t, 256> lut = [&] {
			static const OccLut occ;
			std::array<int8_t, 256> t{};
			for (int v = 0; v < 256; ++v) t[v] = pct(occ.p[v]);
			t[0] = -1;  // cell value 0: never observed
			return t;
		}();
		for (size_t i = 0; i < nc; ++i) out[i] = lut[static_cast<uint8_t>(raw[i])];
	}
	else
	{
		for (size_t i = 0; i < nc; ++i) out[i] = raw[i] != 0 ? pct(occupancy_of(raw[i])) : int8_t(-1);
	}
	return out;
}

GridSlam::Entropy GridSlam::entropy() const
{
	std::lock_guard<std::mutex> lk(mtx_);
	const COccupancyGridMap2D& g = best_grid();
	const auto& raw = g.getRawMap();
	const size_t nc = size_t(g.getSizeX()) * g.getSizeY();
	static const std::array<double, 256> hlut = [] {
		std::array<double, 256> t{};
		for (int v = -128; v < 128; ++v)
		{
			const double p = occupancy_of(static_cast<COccupancyGridMap2D::cellType>(v));
			t[static_cast<uint8_t>(static_cast<int8_t>(v))] =
				(p <= 0 || p >= 1) ? 0.0 : -(p * std::log2(p) + (1 - p) * std::log2(1 - p));
		}
		return t;
	}();
	Entropy e;
	e.cells = nc;
	for (size_t i = 0; i < nc && i < raw.size(); ++i)
	{
		const auto c = raw[i];
		double h;
		if constexpr (sizeof(c) == 1) h = hlut[static_cast<uint8_t>(c)];
		else
		{
			const double p = occupancy_of(c);
			h = (p <= 0 || p >= 1) ? 0.0 : -(p * std::log2(p) + (1 - p) * std::log2(1 - p));
		}
		e.H += h;
		e.mapped_cells += (c != 0);
	}
	e.I = double(nc) - e.H;
	if (nc)
	{
		e.mean_H = e.H / nc;
		e.mean_I = e.I / nc;
	}
	e.mapped_area = e.mapped_cells * double(g.getResolution()) * g.getResolution();
	return e;
}
