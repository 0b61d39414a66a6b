//! The 3D side of a log, in Foxglove's well-known schemas (protobuf, from the `foxglove`
//! crate, so every message is an instance of Foxglove's published definition):
//! `foxglove.FrameTransforms` for the frames `world → body → steering` and
//! `body → balancer`, and `foxglove.SceneUpdate` for the planned path, the driven path and a
//! simple bicycle model locked to those frames.
//!
//! Frames: `world` is the ground plane, x east, y north, z up. `body` sits at the rear
//! contact, x forward along the frame, z up when upright; it is the world frame turned by
//! yaw `theta` about z, pitch (nose up positive, the wheelie) about y and roll `alpha`
//! (positive to the right seen from behind, as in the thesis' Fig. 2.7) about x.
//! `steering` sits at the front contact, turned by the front wheel direction
//! `phi = atan(b sigma)` about the body's z (the head angle is not drawn). `balancer` sits
//! at the balancer joint, height `l` above the rear contact, turned by `beta` about x.

use foxglove::schemas::{
    Color, CubePrimitive, CylinderPrimitive, Duration, FrameTransform, FrameTransforms,
    LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp,
    Vector3, line_primitive,
};

use draisine_engine::plant::Observation;

/// Dimensions of the bicycle model drawn in the 3D panel, m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BicycleGeometry {
    /// Wheelbase `b`.
    pub wheelbase_m: f64,
    /// Wheel radius (not in Table 2.1; drawing only).
    pub wheel_radius_m: f64,
    /// Ground to the balancer joint, `l`.
    pub balancer_joint_height_m: f64,
    /// Balancer joint to the balancer's centre of mass, `h_b`.
    pub balancer_arm_m: f64,
}

impl Default for BicycleGeometry {
    /// Keo's dimensions from the thesis' Table 2.1 (`b` = 1.06 m, `l` = 0.68 m,
    /// `h_b` = 0.22 m); the wheel radius, which the table does not give, is drawn at
    /// 0.25 m.
    fn default() -> Self {
        BicycleGeometry {
            wheelbase_m: 1.06,
            wheel_radius_m: 0.25,
            balancer_joint_height_m: 0.68,
            balancer_arm_m: 0.22,
        }
    }
}

/// The world frame's name.
pub const WORLD: &str = "world";
/// The bicycle frame's name.
pub const BODY: &str = "body";
/// The front wheel's frame name.
pub const STEERING: &str = "steering";
/// The balancer's frame name.
pub const BALANCER: &str = "balancer";

/// A Foxglove timestamp for a time in seconds since the start of the run.
pub fn timestamp(t_s: f64) -> Timestamp {
    let ns = seconds_to_ns(t_s);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// Seconds since the start of the run as MCAP nanoseconds (negative and non-finite
/// times clamp to 0).
pub fn seconds_to_ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).round() as u64
    } else {
        0
    }
}

/// The unit quaternion of a rotation by `angle` about a unit axis.
fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let (s, c) = (angle / 2.0).sin_cos();
    [axis[0] * s, axis[1] * s, axis[2] * s, c]
}

/// Hamilton product `a * b` of quaternions stored `[x, y, z, w]`.
fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn quat(q: [f64; 4]) -> Quaternion {
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

fn vec3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn transform(t_s: f64, parent: &str, child: &str, p: [f64; 3], q: [f64; 4]) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t_s)),
        parent_frame_id: parent.to_string(),
        child_frame_id: child.to_string(),
        translation: Some(vec3(p[0], p[1], p[2])),
        rotation: Some(quat(q)),
    }
}

/// The body's orientation in the world: yaw, then pitch (nose up), then roll.
pub fn body_rotation(o: &Observation) -> [f64; 4] {
    let yaw = axis_angle([0.0, 0.0, 1.0], o.theta);
    // A positive rotation about y pushes the nose down; the wheelie's pitch is nose up.
    let pitch = axis_angle([0.0, 1.0, 0.0], -o.pitch);
    let roll = axis_angle([1.0, 0.0, 0.0], o.alpha);
    mul(mul(yaw, pitch), roll)
}

/// The three transforms of one instant.
pub fn frame_transforms(t_s: f64, o: &Observation, g: &BicycleGeometry) -> FrameTransforms {
    let phi = (g.wheelbase_m * o.sigma).atan();
    FrameTransforms {
        transforms: vec![
            transform(t_s, WORLD, BODY, [o.x, o.y, 0.0], body_rotation(o)),
            transform(
                t_s,
                BODY,
                STEERING,
                [g.wheelbase_m, 0.0, 0.0],
                axis_angle([0.0, 0.0, 1.0], phi),
            ),
            transform(
                t_s,
                BODY,
                BALANCER,
                [0.0, 0.0, g.balancer_joint_height_m],
                axis_angle([1.0, 0.0, 0.0], o.beta),
            ),
        ],
    }
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn pose(x: f64, y: f64, z: f64, q: [f64; 4]) -> Option<Pose> {
    Some(Pose {
        position: Some(vec3(x, y, z)),
        orientation: Some(quat(q)),
    })
}

fn line_strip(points: &[[f64; 2]], thickness_px: f64, c: Option<Color>) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: pose(0.0, 0.0, 0.0, [0.0, 0.0, 0.0, 1.0]),
        thickness: thickness_px,
        scale_invariant: true,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p[0],
                y: p[1],
                z: 0.0,
            })
            .collect(),
        color: c,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn entity(t_s: f64, frame: &str, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t_s)),
        frame_id: frame.to_string(),
        id: id.to_string(),
        // Zero lifetime: the entity stays until replaced or deleted.
        lifetime: Some(Duration::new(0, 0)),
        ..Default::default()
    }
}

/// The planned path as a scene entity in the world frame.
pub fn planned_path(t_s: f64, points: &[[f64; 2]]) -> SceneUpdate {
    let mut e = entity(t_s, WORLD, "planned_path");
    e.lines
        .push(line_strip(points, 3.0, color(0.2, 0.4, 1.0, 0.9)));
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// One piece of the driven path (`index` numbers the pieces, so each is its own entity and
/// Foxglove keeps them all).
pub fn driven_path_piece(t_s: f64, index: u32, points: &[[f64; 2]]) -> SceneUpdate {
    let mut e = entity(t_s, WORLD, &format!("driven_path/{index}"));
    e.lines
        .push(line_strip(points, 2.0, color(0.9, 0.3, 0.1, 1.0)));
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// A simple bicycle: wheels, frame, and the balancer's arm and mass, each locked to its
/// frame so the transforms move it.
pub fn bicycle_model(t_s: f64, g: &BicycleGeometry) -> SceneUpdate {
    let r = g.wheel_radius_m;
    let wheel_axis = axis_angle([1.0, 0.0, 0.0], std::f64::consts::FRAC_PI_2);
    let none = [0.0, 0.0, 0.0, 1.0];
    let wheel = |x: f64| CylinderPrimitive {
        pose: pose(x, 0.0, r, wheel_axis),
        size: Some(vec3(2.0 * r, 2.0 * r, 0.04)),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(0.15, 0.15, 0.15, 1.0),
    };
    let mut body = entity(t_s, BODY, "bicycle/frame");
    body.frame_locked = true;
    body.cylinders.push(wheel(0.0));
    let frame_len = g.wheelbase_m;
    body.cubes.push(CubePrimitive {
        pose: pose(frame_len / 2.0, 0.0, r + 0.1, none),
        size: Some(vec3(frame_len, 0.05, 0.05)),
        color: color(0.8, 0.1, 0.1, 1.0),
    });
    body.cubes.push(CubePrimitive {
        pose: pose(0.0, 0.0, (r + g.balancer_joint_height_m) / 2.0, none),
        size: Some(vec3(0.05, 0.05, (g.balancer_joint_height_m - r).max(0.05))),
        color: color(0.8, 0.1, 0.1, 1.0),
    });
    let mut steering = entity(t_s, STEERING, "bicycle/front_wheel");
    steering.frame_locked = true;
    steering.cylinders.push(wheel(0.0));
    let mut balancer = entity(t_s, BALANCER, "bicycle/balancer");
    balancer.frame_locked = true;
    balancer.cubes.push(CubePrimitive {
        pose: pose(0.0, 0.0, g.balancer_arm_m / 2.0, none),
        size: Some(vec3(0.03, 0.03, g.balancer_arm_m)),
        color: color(0.3, 0.3, 0.3, 1.0),
    });
    balancer.spheres.push(SpherePrimitive {
        pose: pose(0.0, 0.0, g.balancer_arm_m, none),
        size: Some(vec3(0.15, 0.15, 0.15)),
        color: color(0.1, 0.6, 0.2, 1.0),
    });
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![body, steering, balancer],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
        let p = [v[0], v[1], v[2], 0.0];
        let conj = [-q[0], -q[1], -q[2], q[3]];
        let r = mul(mul(q, p), conj);
        [r[0], r[1], r[2]]
    }

    #[test]
    fn positive_roll_leans_right_and_positive_pitch_lifts_the_nose() {
        // Thesis Fig. 2.7: alpha > 0 leans the frame to the right seen from behind. With x
        // forward and y left, the top of the frame moves to -y.
        let o = Observation {
            alpha: 0.3,
            ..Default::default()
        };
        let up = rotate(body_rotation(&o), [0.0, 0.0, 1.0]);
        assert!((up[1] + 0.3f64.sin()).abs() < 1e-12, "{up:?}");
        let o = Observation {
            pitch: 0.2,
            ..Default::default()
        };
        let nose = rotate(body_rotation(&o), [1.0, 0.0, 0.0]);
        assert!((nose[2] - 0.2f64.sin()).abs() < 1e-12, "{nose:?}");
    }

    #[test]
    fn yaw_turns_the_frame_about_the_vertical() {
        let o = Observation {
            theta: std::f64::consts::FRAC_PI_2,
            ..Default::default()
        };
        let forward = rotate(body_rotation(&o), [1.0, 0.0, 0.0]);
        assert!((forward[1] - 1.0).abs() < 1e-12, "{forward:?}");
    }

    #[test]
    fn timestamps_split_seconds_and_nanoseconds() {
        let t = timestamp(12.345_678_9);
        assert_eq!((t.sec(), t.nsec()), (12, 345_678_900));
        assert_eq!(seconds_to_ns(-1.0), 0);
        assert_eq!(seconds_to_ns(f64::NAN), 0);
    }
}
