//! `draisine model ...`: linearisation and zero-input responses of the thesis model.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use draisine_sim::ModelParams;
use draisine_sim::full::Locks;
use draisine_sim::linear::{self, About};
use draisine_sim::response::{self, Integrator, ResponseModel, Setup};
use draisine_sim::robot::{Robot, load_file, load_str};
use miette::{IntoDiagnostic, WrapErr, miette};

/// The thesis robot, built in (the same file as `missions/robots/passol.ron`).
const PASSOL: &str = include_str!("../../missions/robots/passol.ron");

/// Model tools.
#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// Linearise the balancer-only model (2.30) about an equilibrium: A, B, eigenvalues;
    /// with --speed also the steering frame model (2.34) and self-stabilisation (2.38).
    Linearize(LinearizeArgs),
    /// The zero-input response from an initial state (thesis Figs 2.10–2.12): the extrema,
    /// final value and energy drift of the output samples, optionally every sample as CSV.
    Response(ResponseArgs),
}

/// `draisine model linearize`.
#[derive(Debug, clap::Args)]
pub struct LinearizeArgs {
    /// Robot file (default: the built-in thesis robot, passol).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Equilibrium: upright (2.31) or downward (2.32).
    #[arg(long, value_enum, default_value = "upright")]
    about: AboutArg,
    /// Speed v_r, m/s: adds (2.34) and (2.38) at this speed.
    #[arg(long)]
    speed: Option<f64>,
    /// Print JSON (keys "A", "B", "eigenvalues", ...).
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum AboutArg {
    Upright,
    Downward,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum ConfigArg {
    /// Case 1, (2.30).
    BalancerOnly,
    /// The full model (2.26).
    Full,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum IntegratorArg {
    Rk4,
    Dopri5,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LockArg {
    Balancer,
    Steering,
    RearSpeed,
}

/// `draisine model response`.
#[derive(Debug, clap::Args)]
pub struct ResponseArgs {
    /// Robot file (default: the built-in thesis robot, passol).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Which model.
    #[arg(long, value_enum)]
    config: ConfigArg,
    /// Initial state, e.g. "alpha=170deg,beta=-10deg" (others zero; units deg, rad,
    /// deg/s, rad/s, m, m/s, 1/m or SI).
    #[arg(long, default_value = "")]
    init: String,
    /// Rear wheel speed v_r at the start, m/s (full model).
    #[arg(long, default_value_t = 0.0)]
    speed: f64,
    /// Joints locked by Lagrange multipliers (full model), e.g. --lock balancer,steering.
    #[arg(long, value_enum, value_delimiter = ',')]
    lock: Vec<LockArg>,
    /// Duration, s.
    #[arg(long)]
    duration: f64,
    /// Output interval (and RK4 step), s. The extrema and the energy drift printed are
    /// taken over these samples (with dopri5, not at its own steps in between).
    #[arg(long)]
    dt: f64,
    /// Integrator.
    #[arg(long, value_enum, default_value = "rk4")]
    integrator: IntegratorArg,
    /// Write the response as CSV here (columns t and every state, SI units).
    #[arg(long)]
    csv: Option<PathBuf>,
}

fn robot(path: &Option<PathBuf>) -> miette::Result<Robot> {
    match path {
        Some(p) => load_file(p).map_err(miette::Report::new),
        None => load_str(PASSOL, "passol.ron (built in)").map_err(miette::Report::new),
    }
}

/// Run the command.
pub fn run(cmd: ModelCommand) -> miette::Result<ExitCode> {
    match cmd {
        ModelCommand::Linearize(a) => linearize(a),
        ModelCommand::Response(a) => response(a),
    }
}

fn fmt_eig(e: &[f64; 2]) -> String {
    if e[1] == 0.0 {
        format!("{:.4}", e[0])
    } else {
        format!("{:.4}{:+.4}i", e[0], e[1])
    }
}

/// `writeln!` into a `String` (cannot fail).
macro_rules! outln {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

/// Print `text` to stdout; a closed pipe (`| head`) is not an error.
fn emit(text: &str) -> miette::Result<ExitCode> {
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(miette!("cannot write to stdout: {e}"))
        }
        _ => Ok(ExitCode::SUCCESS),
    }
}

fn linearize(a: LinearizeArgs) -> miette::Result<ExitCode> {
    let p = ModelParams::from_robot(&robot(&a.robot)?);
    if let Some(v) = a.speed
        && !v.is_finite()
    {
        return Err(miette!("--speed must be a finite number of m/s, got {v}"));
    }
    let about = match a.about {
        AboutArg::Upright => About::Upright,
        AboutArg::Downward => About::Downward,
    };
    let r = linear::report(&p, about, a.speed);
    if a.json {
        let json = serde_json::to_string_pretty(&r).into_diagnostic()?;
        return emit(&format!("{json}\n"));
    }
    let eq = match about {
        About::Upright => "(2.31), about alpha = 0, beta = 0",
        About::Downward => "(2.32), about alpha = 180 deg, beta = 0 (state alpha - pi)",
    };
    let mut out = String::new();
    outln!(out, "balancer-only model {eq}");
    outln!(out, "states: {}    input: {}", r.states.join(", "), r.input);
    outln!(out, "A =");
    for row in &r.a {
        outln!(
            out,
            "  [{}]",
            row.iter()
                .map(|v| format!("{v:10.4}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    outln!(
        out,
        "B = [{}]",
        r.b.iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    outln!(
        out,
        "eigenvalues: {}",
        r.eigenvalues
            .iter()
            .map(fmt_eig)
            .collect::<Vec<_>>()
            .join(", ")
    );
    outln!(
        out,
        "numerical Jacobian of (2.30) differs by at most {:.1e}",
        r.numerical_jacobian_max_diff
    );
    if let Some(s) = &r.at_speed {
        outln!(out, "at v_r = {} m/s:", s.v_r);
        outln!(
            out,
            "  (2.34) alpha_ddot = {:.4} alpha + {:.4} sigma + {:.4} sigma_dot",
            s.steering_a[1][0],
            s.steering_b[1][0],
            s.steering_b[1][1]
        );
        let st = &s.self_stability;
        outln!(
            out,
            "  (2.38) alpha_ddot + {:.4} alpha_dot + {:.4} alpha = 0",
            st.damping,
            st.stiffness
        );
        outln!(
            out,
            "  eigenvalues: {}",
            s.self_stability_eigenvalues
                .iter()
                .map(fmt_eig)
                .collect::<Vec<_>>()
                .join(", ")
        );
        outln!(
            out,
            "  self-stability speed V_c = {:.4} m/s ({})",
            st.critical_speed,
            if s.v_r > st.critical_speed {
                "above"
            } else {
                "below"
            }
        );
    }
    emit(&out)
}

fn response(a: ResponseArgs) -> miette::Result<ExitCode> {
    let p = ModelParams::from_robot(&robot(&a.robot)?);
    if !(a.dt > 0.0 && a.dt.is_finite()) {
        return Err(miette!(
            "--dt must be a positive number of seconds, got {}",
            a.dt
        ));
    }
    if !(a.duration >= 0.0 && a.duration.is_finite()) {
        return Err(miette!(
            "--duration must be a non-negative number of seconds, got {}",
            a.duration
        ));
    }
    if a.duration / a.dt > 1e8 {
        return Err(miette!(
            "--duration / --dt is {:.0} samples: more than 1e8",
            a.duration / a.dt
        ));
    }
    if !a.speed.is_finite() {
        return Err(miette!("--speed must be finite"));
    }
    let model = match a.config {
        ConfigArg::BalancerOnly => {
            if !a.lock.is_empty() || a.speed != 0.0 {
                return Err(miette!(
                    "--lock and --speed apply to --config full (balancer-only stands still with the steering locked)"
                ));
            }
            ResponseModel::BalancerOnly
        }
        ConfigArg::Full => ResponseModel::Full(Locks {
            balancer: a.lock.contains(&LockArg::Balancer),
            steering: a.lock.contains(&LockArg::Steering),
            rear_speed: a.lock.contains(&LockArg::RearSpeed),
        }),
    };
    let init = response::parse_init(&a.init, model.state_names()).map_err(|e| miette!("{e}"))?;
    let setup = Setup {
        model,
        init: &init,
        speed: a.speed,
        duration: a.duration,
        dt: a.dt,
        integrator: match a.integrator {
            IntegratorArg::Rk4 => Integrator::Rk4,
            IntegratorArg::Dopri5 => Integrator::Dopri5,
        },
    };
    let names = model.state_names();
    // The samples are kept only to be written as CSV (after the run, so that the time
    // printed is the integration's alone).
    let mut rows: Vec<f64> = Vec::new();
    if a.csv.is_some() {
        rows.reserve(setup.samples() * (names.len() + 1));
    }
    let start = Instant::now();
    let r = setup
        .run(&p, |t, x| {
            if a.csv.is_some() {
                rows.push(t);
                rows.extend_from_slice(x);
            }
        })
        .map_err(|e| {
            miette!(
                "the integration failed: {e} (the free steering of (2.26) has neither stop nor \
                 damping, so a leaning bicycle steers without bound: try --lock steering)"
            )
        })?;
    let secs = start.elapsed().as_secs_f64();
    if let Some(path) = &a.csv {
        let mut columns = vec!["t"];
        columns.extend_from_slice(names);
        let file = std::fs::File::create(path)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot create {}", path.display()))?;
        response::write_csv(
            std::io::BufWriter::new(file),
            &columns,
            rows.chunks_exact(columns.len()),
        )
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write {}", path.display()))?;
    }
    let mut out = String::new();
    for (i, name) in names.iter().enumerate() {
        outln!(
            out,
            "{name:>10}: min {:12.6} max {:12.6} final {:12.6}",
            r.min[i],
            r.max[i],
            r.last[i]
        );
    }
    let rate = if secs > 0.0 {
        r.steps as f64 / secs
    } else {
        f64::INFINITY
    };
    outln!(
        out,
        "steps: {} in {:.3} s ({:.3e} steps/s)",
        r.steps,
        secs,
        rate
    );
    outln!(
        out,
        "energy drift (max |E - E0| / |E0|): {:.3e}",
        r.energy_drift
    );
    if let Some(path) = &a.csv {
        outln!(out, "wrote {} rows to {}", r.samples, path.display());
    }
    emit(&out)
}
