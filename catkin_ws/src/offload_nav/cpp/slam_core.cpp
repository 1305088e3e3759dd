// offload_nav._slam_core: GridSlam: construction, the back-ends, scan processing.
#include "slam_core.hpp"

#include <fstream>

namespace
{
std::string read_text_file(const std::string& path)
{
	std::ifstream f(path);
	if (!f) throw std::invalid_argument("MRPT ini file not found or unreadable: '" + path + "'");
	std::stringstream ss;
	ss << f.rdbuf();
	return ss.str();
}
}  // namespace

GridSlam::GridSlam(SlamCoreOptions o) : opts_(std::move(o))
{
	if (opts_.method != "icp" && opts_.method != "rbpf" && opts_.method != "graph")
		throw std::invalid_argument("method must be 'icp', 'rbpf' or 'graph', got '" + opts_.method + "'");
	for (double v : {opts_.resolution, opts_.map_size, opts_.laser_x, opts_.laser_y, opts_.laser_z,
					 opts_.laser_yaw})
		if (!std::isfinite(v)) throw std::invalid_argument("non-finite construction parameter");
	// The ini is read once: reset() rebuilds from this exact text, whatever happens to the file.
	cfg_.setContent(read_text_file(opts_.ini_path));
	build();  // throws on bad options (a resolution or particle count out of range)
}

void GridSlam::reset()
{
	std::lock_guard<std::mutex> lk(mtx_);
	build();
}

bool GridSlam::process(const float* ranges, size_t n, double angle_min, double angle_inc, double range_min,
			 double range_max, double ox, double oy, double oyaw, double stamp)
{
	std::lock_guard<std::mutex> lk(mtx_);
	const auto t0 = std::chrono::steady_clock::now();

	// --- odometry increment since the previous call (zero on the first: it defines the map origin)
	const CPose2D odo(ox, oy, oyaw);
	CPose2D incr(0, 0, 0);
	if (have_prev_odo_) incr = odo - prev_odo_;
	prev_odo_ = odo;
	have_prev_odo_ = true;

	bool inserted;
	if (graph_)
	{
		if (n_updates_ == 0 && opts_.origin_at_odom) graph_->set_origin(odo);
		inserted = graph_->process(ranges, n, angle_min, angle_inc, range_min, range_max, incr, stamp);
		last_degenerate_ = graph_->last_degenerate();
	}
	else
	{
		if (n_updates_ == 0 && opts_.origin_at_odom) particle_->set_origin(odo);
		inserted = particle_->process(ranges, n, angle_min, angle_inc, range_min, range_max, incr, stamp);
		last_degenerate_ = particle_->last_degenerate();
	}
	n_keyframes_ += inserted;
	++n_updates_;
	last_inserted_ = inserted;
	last_update_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
	return inserted;
}

std::vector<std::array<double, 4>> GridSlam::trajectory() const
{
	std::lock_guard<std::mutex> lk(mtx_);
	return graph_ ? graph_->trajectory() : particle_->trajectory();
}

std::array<double, 3> GridSlam::pose() const
{
	std::lock_guard<std::mutex> lk(mtx_);
	const CPose2D p = graph_ ? graph_->pose() : particle_->pose();
	return {p.x(), p.y(), p.phi()};
}

offload_nav::GraphSlamOptions GridSlam::graph_options() const
{
	offload_nav::GraphSlamOptions g;
	const auto& s = opts_.section;
	g.resolution = opts_.resolution > 0 ? opts_.resolution : cfg_.read_double(s, "resolution", g.resolution);
	g.keyframe_distance = cfg_.read_double(s, "keyframe_distance", g.keyframe_distance);
	g.keyframe_angle_deg = cfg_.read_double(s, "keyframe_angle_deg", g.keyframe_angle_deg);
	g.keyframe_range_fraction = cfg_.read_double(s, "keyframe_range_fraction", g.keyframe_range_fraction);
	g.local_map_reach = cfg_.read_double(s, "local_map_reach", g.local_map_reach);
	g.local_map_max_keyframes = cfg_.read_int(s, "local_map_max_keyframes", g.local_map_max_keyframes);
	g.beam_gap_cells = cfg_.read_double(s, "beam_gap_cells", g.beam_gap_cells);
	g.min_hit_fraction = cfg_.read_double(s, "min_hit_fraction", g.min_hit_fraction);
	g.min_match_range_cells = cfg_.read_double(s, "min_match_range_cells", g.min_match_range_cells);
	g.min_goodness = cfg_.read_double(s, "min_goodness", g.min_goodness);
	g.loop_radius = cfg_.read_double(s, "loop_radius", g.loop_radius);
	g.loop_radius_growth = cfg_.read_double(s, "loop_radius_growth", g.loop_radius_growth);
	g.loop_radius_max = cfg_.read_double(s, "loop_radius_max", g.loop_radius_max);
	g.loop_min_path = cfg_.read_double(s, "loop_min_path", g.loop_min_path);
	g.loop_submap_reach = cfg_.read_double(s, "loop_submap_reach", g.loop_submap_reach);
	g.loop_min_goodness = cfg_.read_double(s, "loop_min_goodness", g.loop_min_goodness);
	g.loop_window = cfg_.read_double(s, "loop_window", g.loop_window);
	g.loop_window_max = cfg_.read_double(s, "loop_window_max", g.loop_window_max);
	g.loop_window_phi_deg = cfg_.read_double(s, "loop_window_phi_deg", g.loop_window_phi_deg);
	g.loop_min_score = cfg_.read_double(s, "loop_min_score", g.loop_min_score);
	g.loop_ambiguity = cfg_.read_double(s, "loop_ambiguity", g.loop_ambiguity);
	g.loop_confirmations = cfg_.read_int(s, "loop_confirmations", g.loop_confirmations);
	g.loop_confirm_path = cfg_.read_double(s, "loop_confirm_path", g.loop_confirm_path);
	g.loop_candidates = cfg_.read_int(s, "loop_candidates", g.loop_candidates);
	g.loop_outlier_trans = cfg_.read_double(s, "loop_outlier_trans", g.loop_outlier_trans);
	g.loop_outlier_rot_deg = cfg_.read_double(s, "loop_outlier_rot_deg", g.loop_outlier_rot_deg);
	g.edge_std_xy = cfg_.read_double(s, "edge_std_xy", g.edge_std_xy);
	g.odom_std_factor = cfg_.read_double(s, "odom_std_factor", g.odom_std_factor);
	g.optimizer_iterations = cfg_.read_int(s, "optimizer_iterations", g.optimizer_iterations);
	g.optimize_every = cfg_.read_int(s, "optimize_every", g.optimize_every);
	g.loop_max_weak_std = cfg_.read_double(s, "loop_max_weak_std", g.loop_max_weak_std);
	g.loop_max_conflict = cfg_.read_double(s, "loop_max_conflict", g.loop_max_conflict);
	g.laser_x = opts_.laser_x;
	g.laser_y = opts_.laser_y;
	g.laser_yaw = opts_.laser_yaw;
	if (opts_.map_size > 0) g.initial_extent = opts_.map_size;
	return g;
}

offload_nav::ParticleSlamOptions GridSlam::particle_options() const
{
	offload_nav::ParticleSlamOptions g;
	const auto& s = opts_.section;
	g.resolution = opts_.resolution > 0 ? opts_.resolution : cfg_.read_double(s, "resolution", g.resolution);
	g.particles = opts_.particles > 0 ? opts_.particles : cfg_.read_int(s, "particles", g.particles);
	g.keyframe_distance = cfg_.read_double(s, "keyframe_distance", g.keyframe_distance);
	g.keyframe_angle_deg = cfg_.read_double(s, "keyframe_angle_deg", g.keyframe_angle_deg);
	g.keyframe_range_fraction = cfg_.read_double(s, "keyframe_range_fraction", g.keyframe_range_fraction);
	g.local_map_reach = cfg_.read_double(s, "local_map_reach", g.local_map_reach);
	g.local_map_max_keyframes = cfg_.read_int(s, "local_map_max_keyframes", g.local_map_max_keyframes);
	g.revisit_reach = cfg_.read_double(s, "revisit_reach", g.revisit_reach);
	g.revisit_max_keyframes = cfg_.read_int(s, "revisit_max_keyframes", g.revisit_max_keyframes);
	g.beam_gap_cells = cfg_.read_double(s, "beam_gap_cells", g.beam_gap_cells);
	g.min_hit_fraction = cfg_.read_double(s, "min_hit_fraction", g.min_hit_fraction);
	g.min_match_range_cells = cfg_.read_double(s, "min_match_range_cells", g.min_match_range_cells);
	g.min_goodness = cfg_.read_double(s, "min_goodness", g.min_goodness);
	g.noise_xy_per_m = cfg_.read_double(s, "noise_xy_per_m", g.noise_xy_per_m);
	g.noise_phi_per_rad = cfg_.read_double(s, "noise_phi_per_rad", g.noise_phi_per_rad);
	g.noise_phi_per_m = cfg_.read_double(s, "noise_phi_per_m", g.noise_phi_per_m);
	g.likelihood_sigma_cells = cfg_.read_double(s, "likelihood_sigma_cells", g.likelihood_sigma_cells);
	g.likelihood_points = cfg_.read_double(s, "likelihood_points", g.likelihood_points);
	g.resample_threshold = cfg_.read_double(s, "resample_threshold", g.resample_threshold);
	g.max_match_points = cfg_.read_int(s, "max_match_points", g.max_match_points);
	g.seed = static_cast<uint32_t>(opts_.seed >= 0 ? opts_.seed : 0);
	g.laser = {opts_.laser_x, opts_.laser_y, opts_.laser_yaw};
	if (opts_.map_size > 0) g.initial_extent = opts_.map_size;
	return g;
}

void GridSlam::build(const CPose2D* x0)
{
	// Destroy the previous back-end (and every map, keyframe and particle it owns) before making the
	// next, so peak memory does not double on reset.
	graph_.reset();
	particle_.reset();
	if (opts_.method == "graph")
	{
		graph_ = std::make_unique<offload_nav::PoseGraphSlam>(graph_options());
		if (x0) graph_->set_origin(*x0);
	}
	else
	{
		particle_ = std::make_unique<offload_nav::ParticleSlam>(particle_options());
		if (x0) particle_->set_origin(*x0);
	}
	have_prev_odo_ = false;
	n_updates_ = n_keyframes_ = 0;
	last_update_ms_ = 0;
	last_inserted_ = false;
}

const COccupancyGridMap2D& GridSlam::best_grid() const
{
	return graph_ ? graph_->grid() : particle_->grid();
}
