//! The scene's entities from plain numbers: the vehicle, paths and obstacles as Foxglove
//! primitives, and the colour scale of clearance.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, Duration, LinePrimitive, Point3, Pose, Quaternion,
    SceneEntity, SpherePrimitive, TextPrimitive, Timestamp, Vector3, line_primitive,
};

/// The fixed frame every entity is drawn in.
pub const WORLD_FRAME: &str = "world";

/// Clearance below which a safety sphere turns from green to amber \[m\].
pub const CLOSE_CLEARANCE_M: f64 = 0.25;

/// How long the entities refreshed with every pose, obstacle set or plan stay drawn without a
/// refresh \[s\]: a stopped controller's plan, or an obstacle whose deletion a lossy viewer
/// dropped, vanishes after it.
pub const LIFETIME_S: i32 = 2;

/// A Foxglove timestamp of `ns` nanoseconds since the epoch (saturating in 2106).
pub fn timestamp(ns: u64) -> Timestamp {
    let (sec, nsec) = (ns / 1_000_000_000, (ns % 1_000_000_000) as u32);
    u32::try_from(sec)
        .ok()
        .and_then(|sec| Timestamp::new_checked(sec, nsec))
        .unwrap_or(Timestamp::MAX)
}

/// The rotation by `yaw` about the z axis.
pub fn yaw_rotation(yaw: f64) -> Quaternion {
    let h = 0.5 * yaw;
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: h.sin(),
        w: h.cos(),
    }
}

/// A point as a Foxglove vector.
pub fn vector(p: [f64; 3]) -> Vector3 {
    Vector3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// The pose at `p` heading `yaw`.
pub fn pose(p: [f64; 3], yaw: f64) -> Pose {
    Pose {
        position: Some(vector(p)),
        orientation: Some(yaw_rotation(yaw)),
    }
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The colour of a safety sphere at clearance `c` \[m\]: red inside, amber within
/// [`CLOSE_CLEARANCE_M`], green beyond; translucent so the body shows through.
pub fn clearance_colour(c: f64) -> Color {
    if c < 0.0 {
        rgba(0.9, 0.1, 0.1, 0.45)
    } else if c < CLOSE_CLEARANCE_M {
        rgba(1.0, 0.65, 0.0, 0.3)
    } else {
        rgba(0.1, 0.75, 0.3, 0.18)
    }
}

/// Colours of the paths.
pub const REFERENCE_COLOUR: Color = rgba(0.2, 0.4, 1.0, 0.9);
/// The flown path.
pub const FLOWN_COLOUR: Color = rgba(0.1, 0.1, 0.1, 0.9);
/// The NMPC's plan.
pub const PLAN_COLOUR: Color = rgba(0.85, 0.1, 0.85, 1.0);

fn entity(id: &str, ns: u64) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(ns)),
        frame_id: WORLD_FRAME.to_string(),
        id: id.to_string(),
        ..SceneEntity::default()
    }
}

/// An entity that vanishes [`LIFETIME_S`] after `ns` unless refreshed.
fn fleeting(id: &str, ns: u64) -> SceneEntity {
    SceneEntity {
        lifetime: Some(Duration::new(LIFETIME_S, 0)),
        ..entity(id, ns)
    }
}

/// The vehicle at `position` heading `yaw`: a flat body, an arrow along its heading and, when
/// it has one, a sphere of its radius.
pub fn vehicle(ns: u64, position: [f64; 3], yaw: f64, radius_m: f64) -> SceneEntity {
    let at = pose(position, yaw);
    let mut e = fleeting("vehicle", ns);
    e.cubes.push(CubePrimitive {
        pose: Some(at),
        size: Some(vector([0.5, 0.5, 0.12])),
        color: Some(rgba(0.15, 0.15, 0.2, 1.0)),
    });
    e.arrows.push(ArrowPrimitive {
        pose: Some(at),
        shaft_length: 0.45,
        shaft_diameter: 0.05,
        head_length: 0.15,
        head_diameter: 0.12,
        color: Some(rgba(1.0, 0.3, 0.0, 1.0)),
    });
    if radius_m > 0.0 {
        let d = 2.0 * radius_m;
        e.spheres.push(SpherePrimitive {
            pose: Some(at),
            size: Some(vector([d, d, d])),
            color: Some(rgba(0.3, 0.3, 0.35, 0.2)),
        });
    }
    e
}

/// A polyline through `points` (drawn until replaced).
pub fn path(id: &str, ns: u64, points: &[[f64; 3]], colour: Color, thickness: f64) -> SceneEntity {
    let mut e = entity(id, ns);
    e.lines.push(LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose([0.0; 3], 0.0)),
        thickness,
        scale_invariant: false,
        points: points
            .iter()
            .map(|p| Point3 {
                x: p[0],
                y: p[1],
                z: p[2],
            })
            .collect(),
        color: Some(colour),
        colors: Vec::new(),
        indices: Vec::new(),
    });
    e
}

/// The id of obstacle `id`'s entity.
pub fn obstacle_id(id: u32) -> String {
    format!("obstacle/{id}")
}

/// Obstacle `id` of radius `radius` at `centre`: its body, its safety sphere (`radius +
/// r_safe`) coloured by the vehicle's `clearance` from it (`None`: no vehicle pose yet) and a
/// label.
pub fn obstacle(
    ns: u64,
    id: u32,
    centre: [f64; 3],
    radius: f64,
    safety_radius_m: f64,
    clearance: Option<f64>,
) -> SceneEntity {
    let at = pose(centre, 0.0);
    let mut e = fleeting(&obstacle_id(id), ns);
    let body = 2.0 * radius;
    e.spheres.push(SpherePrimitive {
        pose: Some(at),
        size: Some(vector([body, body, body])),
        color: Some(rgba(0.45, 0.45, 0.45, 0.95)),
    });
    let safe = 2.0 * (radius + safety_radius_m);
    e.spheres.push(SpherePrimitive {
        pose: Some(at),
        size: Some(vector([safe, safe, safe])),
        color: Some(clearance_colour(clearance.unwrap_or(f64::INFINITY))),
    });
    let label = match clearance {
        Some(c) => format!("o{id} {c:.2} m"),
        None => format!("o{id}"),
    };
    e.texts.push(TextPrimitive {
        pose: Some(pose(
            [
                centre[0],
                centre[1],
                centre[2] + radius + safety_radius_m + 0.1,
            ],
            0.0,
        )),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(rgba(0.0, 0.0, 0.0, 1.0)),
        text: label,
    });
    e
}

/// The NMPC's plan through `points`, vanishing [`LIFETIME_S`] after `ns` unless replaced.
pub fn plan(ns: u64, points: &[[f64; 3]]) -> SceneEntity {
    SceneEntity {
        lifetime: Some(Duration::new(LIFETIME_S, 0)),
        ..path("plan", ns, points, PLAN_COLOUR, 0.05)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_rotates_about_z() {
        let q = yaw_rotation(std::f64::consts::FRAC_PI_2);
        assert!((q.z - 0.5f64.sqrt()).abs() < 1e-12 && (q.w - 0.5f64.sqrt()).abs() < 1e-12);
        assert_eq!((q.x, q.y), (0.0, 0.0));
    }

    #[test]
    fn timestamps_split_and_saturate() {
        let t = timestamp(12_345_000_000_789);
        assert_eq!((t.sec(), t.nsec()), (12_345, 789));
        assert_eq!(timestamp(u64::MAX), Timestamp::MAX);
    }

    #[test]
    fn clearance_colours_order_red_amber_green() {
        assert!(clearance_colour(-0.01).r > 0.8 && clearance_colour(-0.01).g < 0.2);
        assert!(clearance_colour(0.1).r > 0.9 && clearance_colour(0.1).g > 0.5);
        assert!(clearance_colour(1.0).g > clearance_colour(1.0).r);
    }

    #[test]
    fn an_obstacle_has_a_body_a_safety_sphere_and_a_label() {
        let e = obstacle(5, 3, [1.0, 2.0, 3.0], 0.2, 0.4, Some(-0.05));
        assert_eq!(e.id, "obstacle/3");
        let sizes: Vec<f64> = e
            .spheres
            .iter()
            .filter_map(|s| s.size.map(|v| v.x))
            .collect();
        assert_eq!(sizes.len(), 2);
        assert!((sizes[0] - 0.4).abs() < 1e-12 && (sizes[1] - 1.2).abs() < 1e-12);
        assert_eq!(e.texts[0].text, "o3 -0.05 m");
        assert_eq!(e.spheres[1].color, Some(clearance_colour(-0.05)));
    }
}
