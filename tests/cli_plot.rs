//! `draisine plot` through the command line: every example mission gives a valid PNG (and
//! SVG on request) of its planned path; a mission that fails its checks is not drawn.

use std::path::{Path, PathBuf};

mod common;

use common::{draisine_output as draisine, temp_dir};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn examples() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("missions/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    v.sort();
    v
}

/// Decode a PNG fully (every chunk's CRC and the image data) into RGB(A) pixels.
fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).expect("the PNG exists");
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("valid PNG data");
    let step = info.color_type.samples();
    assert!(step >= 3, "a colour image: {:?}", info.color_type);
    let pixels = buf[..info.buffer_size()]
        .chunks(step)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

#[test]
fn every_example_mission_is_drawn_as_a_valid_png() {
    let dir = temp_dir("examples");
    let missions = examples();
    assert!(missions.len() >= 5, "{missions:?}");
    for mission in &missions {
        let stem = mission.file_stem().and_then(|s| s.to_str()).expect("name");
        let png = dir.join(format!("{stem}.png"));
        let out = draisine(&[
            "plot",
            mission.to_str().expect("utf-8"),
            "--out",
            png.to_str().expect("utf-8"),
            "--svg",
        ]);
        assert!(out.status.success(), "{stem}: {}", text(&out.stderr));
        let (w, h, pixels) = decode(&png);
        assert_eq!((w, h), (1000, 800), "{stem}");
        // Not blank: the frame, grid and labels are dark; the start mark is green
        // (RGB 20, 140, 60 in figures.rs).
        let dark = pixels.iter().filter(|p| p.iter().all(|&c| c < 100)).count();
        assert!(dark > 1000, "{stem}: {dark} dark pixels");
        assert!(pixels.contains(&[20, 140, 60]), "{stem}: no start mark");
        let svg = std::fs::read_to_string(png.with_extension("svg")).expect("the SVG");
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{stem}"
        );
        assert!(svg.contains("planned path"), "{stem}: title");
    }
}

#[test]
fn a_plan_shows_its_segments_speeds_and_mode_changes() {
    // disaster-area (missions/disaster-area.ron) tracks cooperatively (gamma 1), each
    // segment labelled with its speed, and holds its checkpoint on the balancer: a mode
    // change, written "→ balancer".
    let dir = temp_dir("content");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions");
    let svg_of = |name: &str| {
        let png = dir.join(format!("{name}.png"));
        let out = draisine(&[
            "plot",
            root.join(format!("{name}.ron")).to_str().expect("utf-8"),
            "--out",
            png.to_str().expect("utf-8"),
            "--svg",
        ]);
        assert!(out.status.success(), "{name}: {}", text(&out.stderr));
        std::fs::read_to_string(png.with_extension("svg")).expect("svg")
    };
    let da = svg_of("disaster-area");
    assert!(da.contains("approach 1.0 m/s"), "segment label with speed");
    assert!(da.contains("→ balancer"), "mode change to the balancer");
    assert!(
        da.contains("cooperative γ=1"),
        "the cooperative segments' legend"
    );
    assert!(da.contains("start") && da.contains("end"));
}

#[test]
fn a_rejected_mission_is_not_drawn() {
    let dir = temp_dir("bad");
    let bad = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/missions/bad/negative-length.ron");
    let png = dir.join("bad.png");
    let out = draisine(&[
        "plot",
        bad.to_str().expect("utf-8"),
        "--out",
        png.to_str().expect("utf-8"),
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("negative-length.ron:"),
        "{}",
        text(&out.stderr)
    );
    assert!(!png.exists());
}
