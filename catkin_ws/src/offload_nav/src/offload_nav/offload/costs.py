"""Cost accounting of the offloading decision, per step and per episode, and the temperature model.

* **Scan computation** (the thesis' "computational resources", figure 3.6): range processed x beams,
  summed over every scan processed anywhere. A robot step processes the 1.2 m scan on board; a cloud
  step also has the cloud process the 12 m scan (the robot keeps mapping locally for safety).
* **Robot SLAM CPU time**: the wall time the robot's SLAM actually spent (measured, not modelled).
* **Cloud queries** and **bytes offloaded** (scans up plus maps down, serialized sizes).
* **Energy** (J), a documented model, not a measurement:

  - compute: ``dt * (idle_power + (max_power - idle_power) * load)``; the load of a robot step is
    ``robot_scan_load`` and a cloud step adds ``offload_load`` (serialising, the radio stack). The
    loads follow the thesis' Table 1.1 (local reduced range 25 % CPU, cloud offloading 10 % CPU on
    an Intel Core i7); the powers are those of a low-power Intel Core i3 like the Jackal's
    (about 10 W idle, 35 W at full load), an assumption of ours;
  - radio: ``radio_nj_per_bit`` per bit carried each way (about 10 nJ/bit for 802.11n class radios).

* **Temperature throttling**: away from the optimal temperature the robot computes more slowly; the
  robot SLAM rate is multiplied by ``1 / (1 + throttle_per_degree * max(0, |T - T_opt| - deadband))``
  (the env skips robot SLAM updates accordingly).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from offload_nav.core.params import param, validate


@dataclass
class CostConfig:
    """Energy model and temperature throttling (module docstring)."""
    idle_power: float = param(10.0, "Robot computer power at idle, W", lo=0.0, hi=10000.0)
    max_power: float = param(35.0, "Robot computer power at full load, W (>= idle_power)", lo=0.0, hi=10000.0)
    robot_scan_load: float = param(0.25, "CPU load of on-board mapping with the 1.2 m scan (Table 1.1: 25 %)",
                                   lo=0.0, hi=1.0)
    offload_load: float = param(0.10, "Extra CPU load while offloading (Table 1.1: 10 %)", lo=0.0, hi=1.0)
    radio_nj_per_bit: float = param(10.0, "Radio energy per bit carried, nJ", lo=0.0, hi=1.0e6)
    throttle_per_degree: float = param(0.05, "Robot SLAM slow-down per degree C beyond the deadband",
                                       lo=0.0, hi=100.0)
    throttle_deadband: float = param(5.0, "Degrees C around T_opt without throttling", lo=0.0, hi=1000.0)

    def __post_init__(self):
        validate(self, "CostConfig")
        if self.max_power < self.idle_power:
            from offload_nav.core.params import ConfigError
            raise ConfigError(f"CostConfig: parameter 'max_power' = {self.max_power}: must be >= idle_power "
                              f"({self.idle_power})")


def scan_computation(range_m: float, beams: int) -> float:
    """Range processed x beams for one scan (m x beams)."""
    return float(range_m) * int(beams)


def compute_energy(dt: float, offloading: bool, config: CostConfig) -> float:
    load = config.robot_scan_load + (config.offload_load if offloading else 0.0)
    return dt * (config.idle_power + (config.max_power - config.idle_power) * min(1.0, load))


def radio_energy(n_bytes: float, config: CostConfig) -> float:
    return 8.0 * n_bytes * config.radio_nj_per_bit * 1e-9


def throttle_factor(temperature: float, optimal: float, config: CostConfig) -> float:
    """Fraction (0, 1] of the nominal robot SLAM rate at this temperature."""
    excess = max(0.0, abs(temperature - optimal) - config.throttle_deadband)
    return 1.0 / (1.0 + config.throttle_per_degree * excess)


@dataclass
class EpisodeCosts:
    """Running totals of one episode; :meth:`as_dict` is what every episode reports."""
    steps: int = 0
    sim_time: float = 0.0
    scan_computation: float = 0.0
    robot_slam_cpu_s: float = 0.0
    cloud_slam_cpu_s: float = 0.0
    cloud_queries: int = 0
    cloud_queries_link_down: int = 0
    cloud_maps_received: int = 0
    bytes_up: int = 0
    bytes_down: int = 0
    energy_compute_j: float = 0.0
    energy_radio_j: float = 0.0
    collisions: int = 0
    path_length: float = 0.0

    @property
    def bytes_offloaded(self) -> int:
        return self.bytes_up + self.bytes_down

    @property
    def energy_j(self) -> float:
        return self.energy_compute_j + self.energy_radio_j

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["bytes_offloaded"] = self.bytes_offloaded
        d["energy_j"] = self.energy_j
        return d
