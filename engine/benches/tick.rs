//! One engine tick (guards, transitions, dispatch, clamp, recording into a null
//! recorder; the controller excluded: the behaviour is a no-op) for a 30-mode mission
//! with four failsafes. Target (issue 4): ≤ 1 µs.
//!
//! `cargo bench -p draisine-engine --bench tick`

use criterion::{Criterion, criterion_group, criterion_main};
use draisine_engine::behaviour::{Behaviour, Channels, Reference};
use draisine_engine::limits::Limits;
use draisine_engine::mission::spec::BehaviourSpec;
use draisine_engine::mission::{check, parse};
use draisine_engine::plant::{Command, Observation};
use draisine_engine::record::NullRecorder;
use draisine_engine::registry::{BehaviourRegistry, BuildContext};
use draisine_engine::runtime::Runtime;

struct Idle;

impl Behaviour for Idle {
    fn name(&self) -> &str {
        "idle"
    }
    fn drives(&self) -> Channels {
        Channels::ALL
    }
    fn reset(&mut self, _o: &Observation) {}
    fn update(&mut self, _o: &Observation, r: &Reference, _dt: f64) -> Command {
        Command {
            f_r: r.speed,
            ..Command::default()
        }
    }
}

struct IdleRegistry;

impl BehaviourRegistry for IdleRegistry {
    fn build(
        &self,
        _s: &BehaviourSpec,
        _c: &BuildContext<'_>,
    ) -> Result<Box<dyn Behaviour>, String> {
        Ok(Box::new(Idle))
    }
}

fn thirty_modes() -> String {
    let mut steps = Vec::new();
    for i in 0..28 {
        steps.push(match i % 4 {
            0 => format!(r#"Straight(name: "s{i}", length: "5 m", speed: "0.8 m/s", on: [On(when: "abs(roll) > 5 deg and time_in_mode > 1 s for 20 ms", goto: "s0")])"#),
            1 => format!(r#"Arc(name: "s{i}", radius: "10 m", angle: "45 deg", turn: Left, speed: "0.8 m/s")"#),
            2 => format!(r#"Straight(name: "s{i}", length: "3 m", speed: "0.8 m/s", invariant: "path_error < 2 m")"#),
            _ => format!(r#"Arc(name: "s{i}", radius: "10 m", angle: "45 deg", turn: Right, speed: "0.8 m/s")"#),
        });
    }
    format!(
        r#"Mission(name: "thirty", robot: "robots/passol.ron",
        failsafes: [
            Failsafe(name: "tilt", when: "abs(roll) > 15 deg for 50 ms", then: SafeStop),
            Failsafe(name: "stale", when: "sensor_age > 50 ms", then: SafeStop),
            Failsafe(name: "drive", when: "drive_fault", then: SafeStop),
            Failsafe(name: "off", when: "path_error > 1.5 m for 200 ms", then: SafeStop),
        ],
        steps: [{}])"#,
        steps.join(",\n")
    )
}

fn bench(c: &mut Criterion) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/bench.ron");
    let loaded = parse::load_str(&dir, &thirty_modes()).expect("mission loads");
    let checked = check::check(&loaded, &Limits::default(), &IdleRegistry).expect("mission checks");
    let automaton = checked.automaton;
    assert!(automaton.graph.node_count() >= 30);
    let mut rt = Runtime::new(automaton, &IdleRegistry, Limits::default(), 1e-3).expect("runtime");
    let mut o = Observation {
        front_contact: true,
        ..Observation::default()
    };
    let mut rec = NullRecorder;
    c.bench_function("engine tick, 30-mode mission", |b| {
        b.iter(|| {
            o.t_s += 1e-3;
            std::hint::black_box(rt.tick(std::hint::black_box(&o), None, &mut rec))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
