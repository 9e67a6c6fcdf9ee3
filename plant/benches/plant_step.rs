//! One physics step of the Rapier plant with four vehicles on the paper's
//! road (release build): `cargo bench -p plant`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use plant::driver::{LaneKeepingDriver, Travel};
use plant::{Plant, PlantConfig, VehicleId};
use roads::Road;
use vehicles::{load_urdf, VehicleSpec};

/// Steps before the scene is rebuilt (30 s of driving, well within the
/// road).
const STEPS_PER_SCENE: u64 = 3000;

struct Scene {
    road: Road,
    plant: Plant,
    cars: Vec<(VehicleId, VehicleSpec, LaneKeepingDriver, f64)>,
}

fn scene() -> Scene {
    let urdf = |f: &str| {
        load_urdf(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../vehicles/urdf")
                .join(f),
        )
        .unwrap()
    };
    let road = Road::paper();
    let mut plant = Plant::new(&road, PlantConfig::default()).unwrap();
    let mut cars = Vec::new();
    // Ego and a lead in the right lane, two oncoming cars in the left lane.
    for (file, s, d, travel, speed) in [
        ("sedan.urdf", 100.0, -2.0, Travel::Forward, 12.0),
        ("van.urdf", 160.0, -2.0, Travel::Forward, 6.0),
        ("sedan.urdf", 900.0, 2.0, Travel::Backward, 10.0),
        ("van.urdf", 1100.0, 2.0, Travel::Backward, 8.0),
    ] {
        let spec = urdf(file);
        let heading = if travel == Travel::Forward {
            0.0
        } else {
            std::f64::consts::PI
        };
        let pose = plant.ground_pose(&spec, s, d, heading).unwrap();
        let id = plant.add_vehicle(spec.clone(), pose, speed).unwrap();
        cars.push((id, spec, LaneKeepingDriver::new(d, travel), speed));
    }
    Scene { road, plant, cars }
}

impl Scene {
    /// One control update (as the actuators see it every step) and one
    /// physics step; only the physics step is timed.
    fn timed_step(&mut self) -> Duration {
        let dt = self.plant.config().dt_s;
        for (id, spec, driver, speed) in &mut self.cars {
            let state = self.plant.state(*id);
            let cmd = driver.command(&self.road, spec, &state, *speed, dt);
            self.plant.set_command(*id, cmd);
        }
        let t = Instant::now();
        self.plant.step();
        t.elapsed()
    }
}

fn bench(c: &mut Criterion) {
    c.bench_function("plant step, 4 vehicles", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0;
            while done < iters {
                let mut s = scene();
                for _ in 0..(iters - done).min(STEPS_PER_SCENE) {
                    total += s.timed_step();
                    done += 1;
                }
            }
            total
        })
    });

    // Median and maximum of single steps over 20 scenes of 30 s each.
    let mut samples: Vec<f64> = Vec::new();
    for _ in 0..20 {
        let mut s = scene();
        for _ in 0..STEPS_PER_SCENE {
            samples.push(s.timed_step().as_secs_f64() * 1e6);
        }
    }
    samples.sort_by(f64::total_cmp);
    let q = |p: f64| samples[((samples.len() - 1) as f64 * p) as usize];
    println!(
        "plant step, 4 vehicles, {} steps: median {:.2} µs, p99 {:.2} µs, max {:.2} µs",
        samples.len(),
        q(0.5),
        q(0.99),
        samples[samples.len() - 1]
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
