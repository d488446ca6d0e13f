"""The critical time each component's default calibration pile steps in, against its Rayleigh
time (old rule): built from the default config's centre values and seed 1 (no step is run)."""
import time
from dem.rigs.calibration import load_calibration_config
from dem.rigs.lifting_cylinder import LiftingCylinderTest

for component in ("seed", "cluster", "stalk", "mixture"):
    cfg = load_calibration_config(component)
    sim_cfg = cfg.simulator
    values = {r.name: 0.5 * (r.low + r.high) for r in cfg.factors.itertuples()}
    t0 = time.perf_counter()
    radius = None
    if component == "seed":
        from dem.materials import load_card_table
        radius = float(load_card_table(sim_cfg.card_path)["shape"]["seed"]["model_radius_m"]["value"])
    test = LiftingCylinderTest(sim_cfg.materials(values), sim_cfg.contact_model(), n_particles=int(sim_cfg.n_particles),
                               seed=1, component="seed", radius_m=radius, radius_sd_m=sim_cfg.radius_sd_m,
                               geometry=sim_cfg.geometry, pour=sim_cfg.pour(1), dt_fraction=sim_cfg.dt_fraction)
    s = test.sim
    print(f"{component:8s} n {sim_cfg.n_particles:5d} dt_fraction {sim_cfg.dt_fraction}: T_R {s.t_rayleigh:.3e} s, "
          f"critical {s.t_critical:.3e} s = {s.t_critical / s.t_rayleigh:.3f} T_R, dt {s.dt:.3e} s "
          f"(set-up {time.perf_counter() - t0:.1f} s)")
