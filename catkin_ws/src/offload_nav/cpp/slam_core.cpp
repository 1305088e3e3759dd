// offload_nav._slam_core: GridSlam: construction, the back-ends, scan processing.
#include "slam_core.hpp"

#include <fstream>
#include <type_traits>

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

void check_method(const std::string& method)
{
	if (method != "icp" && method != "rbpf" && method != "graph")
		throw std::invalid_argument("method must be 'icp', 'rbpf' or 'graph', got '" + method + "'");
}

// The defaults of the particle back-end's methods: "icp" is one particle without proposal noise.
offload_nav::ParticleSlamOptions particle_defaults(const std::string& method)
{
	return method == "icp" ? offload_nav::ParticleSlamOptions::scan_matching() : offload_nav::ParticleSlamOptions{};
}

// The ini keys of each options struct, named as its fields: read_options reads them, default_options
// lists them. Not ini keys: initial_extent (map_size), the laser mount and the seed (construction
// arguments).
#define OFFLOAD_NAV_INI_KEY(field) f(#field, o.field)

template <class F>
void ini_keys(offload_nav::BackendOptions& o, F&& f)
{
	OFFLOAD_NAV_INI_KEY(resolution);
	OFFLOAD_NAV_INI_KEY(keyframe_distance);
	OFFLOAD_NAV_INI_KEY(keyframe_angle_deg);
	OFFLOAD_NAV_INI_KEY(keyframe_range_fraction);
	OFFLOAD_NAV_INI_KEY(local_map_reach);
	OFFLOAD_NAV_INI_KEY(local_map_max_keyframes);
	OFFLOAD_NAV_INI_KEY(beam_gap_cells);
	OFFLOAD_NAV_INI_KEY(min_hit_fraction);
	OFFLOAD_NAV_INI_KEY(min_match_range_cells);
	OFFLOAD_NAV_INI_KEY(min_goodness);
}

template <class F>
void ini_keys(offload_nav::GraphSlamOptions& o, F&& f)
{
	ini_keys(static_cast<offload_nav::BackendOptions&>(o), f);
	OFFLOAD_NAV_INI_KEY(loop_radius);
	OFFLOAD_NAV_INI_KEY(loop_radius_growth);
	OFFLOAD_NAV_INI_KEY(loop_radius_max);
	OFFLOAD_NAV_INI_KEY(loop_min_path);
	OFFLOAD_NAV_INI_KEY(loop_submap_reach);
	OFFLOAD_NAV_INI_KEY(loop_window);
	OFFLOAD_NAV_INI_KEY(loop_window_max);
	OFFLOAD_NAV_INI_KEY(loop_window_phi_deg);
	OFFLOAD_NAV_INI_KEY(loop_min_score);
	OFFLOAD_NAV_INI_KEY(loop_ambiguity);
	OFFLOAD_NAV_INI_KEY(loop_min_goodness);
	OFFLOAD_NAV_INI_KEY(loop_max_weak_std);
	OFFLOAD_NAV_INI_KEY(loop_max_conflict);
	OFFLOAD_NAV_INI_KEY(loop_confirmations);
	OFFLOAD_NAV_INI_KEY(loop_confirm_path);
	OFFLOAD_NAV_INI_KEY(loop_candidates);
	OFFLOAD_NAV_INI_KEY(loop_outlier_trans);
	OFFLOAD_NAV_INI_KEY(loop_outlier_rot_deg);
	OFFLOAD_NAV_INI_KEY(edge_std_xy);
	OFFLOAD_NAV_INI_KEY(odom_std_factor);
	OFFLOAD_NAV_INI_KEY(optimizer_iterations);
	OFFLOAD_NAV_INI_KEY(optimize_every);
}

template <class F>
void ini_keys(offload_nav::ParticleSlamOptions& o, F&& f)
{
	ini_keys(static_cast<offload_nav::BackendOptions&>(o), f);
	OFFLOAD_NAV_INI_KEY(particles);
	OFFLOAD_NAV_INI_KEY(revisit_reach);
	OFFLOAD_NAV_INI_KEY(revisit_max_keyframes);
	OFFLOAD_NAV_INI_KEY(max_match_points);
	OFFLOAD_NAV_INI_KEY(noise_xy_per_m);
	OFFLOAD_NAV_INI_KEY(noise_phi_per_rad);
	OFFLOAD_NAV_INI_KEY(noise_phi_per_m);
	OFFLOAD_NAV_INI_KEY(likelihood_sigma_cells);
	OFFLOAD_NAV_INI_KEY(likelihood_points);
	OFFLOAD_NAV_INI_KEY(resample_threshold);
}
#undef OFFLOAD_NAV_INI_KEY
}  // namespace

GridSlam::GridSlam(SlamCoreOptions o) : opts_(std::move(o))
{
	check_method(opts_.method);
	for (double v : {opts_.resolution, opts_.map_size, opts_.keyframe_distance, opts_.keyframe_angle_deg, opts_.laser.x, opts_.laser.y, opts_.laser_z, opts_.laser.yaw})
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

template <class Options>
Options GridSlam::read_options(Options o) const
{
	const std::string& s = opts_.section;
	ini_keys(o, [&](const char* key, auto& v) {
		if constexpr (std::is_same_v<std::decay_t<decltype(v)>, int>)
			v = cfg_.read_int(s, key, v);
		else
			v = cfg_.read_double(s, key, v);
	});
	if (opts_.resolution > 0) o.resolution = opts_.resolution;
	if (opts_.map_size > 0) o.initial_extent = opts_.map_size;
	if (opts_.keyframe_distance >= 0) o.keyframe_distance = opts_.keyframe_distance;
	if (opts_.keyframe_angle_deg >= 0) o.keyframe_angle_deg = opts_.keyframe_angle_deg;
	o.laser = opts_.laser;
	return o;
}

GridSlam::OptionDefaults GridSlam::default_options(const std::string& method)
{
	check_method(method);
	OptionDefaults out;
	const auto list = [&](const char* key, auto& v) { out.emplace_back(key, v); };
	if (method == "graph")
	{
		offload_nav::GraphSlamOptions o;
		ini_keys(o, list);
	}
	else
	{
		offload_nav::ParticleSlamOptions o = particle_defaults(method);
		ini_keys(o, list);
	}
	return out;
}

void GridSlam::build(const CPose2D* x0)
{
	// Destroy the previous back-end (and every map, keyframe and particle it owns) before making the
	// next, so peak memory does not double on reset.
	graph_.reset();
	particle_.reset();
	if (opts_.method == "graph")
	{
		graph_ = std::make_unique<offload_nav::PoseGraphSlam>(read_options(offload_nav::GraphSlamOptions{}));
		if (x0) graph_->set_origin(*x0);
	}
	else
	{
		offload_nav::ParticleSlamOptions o = read_options(particle_defaults(opts_.method));
		if (opts_.particles > 0) o.particles = opts_.particles;
		o.seed = static_cast<uint32_t>(opts_.seed >= 0 ? opts_.seed : 0);
		particle_ = std::make_unique<offload_nav::ParticleSlam>(o);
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
