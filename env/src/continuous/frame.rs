//! The one place where the world frame's `[f64; 3]` points meet rapier's and parry's glam
//! vectors (`f32`), and where headings become directions.
//!
//! World frame: z up, metres. Heading in radians, 0 = facing +y, positive = turning right
//! (clockwise seen from above), so the facing direction is `(sin h, cos h)`; elevation 0 =
//! level, positive up (MatterSim's conventions).

use rapier3d::math::Vector;

/// A world point as a rapier/parry vector.
pub(crate) fn to_vec3(p: [f64; 3]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
}

/// A rapier/parry vector as a world point.
pub(crate) fn from_vec3(v: Vector) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

/// The unit direction on the floor plane of a heading: `(sin h, cos h)`.
pub fn heading_direction(heading: f64) -> [f64; 2] {
    [heading.sin(), heading.cos()]
}

/// The heading of a direction on the floor plane (the inverse of [`heading_direction`]),
/// in `(−π, π]`.
pub fn heading_of(dx: f64, dy: f64) -> f64 {
    dx.atan2(dy)
}

/// An angle wrapped into `(−π, π]`.
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut w = a.rem_euclid(t);
    if w > std::f64::consts::PI {
        w -= t;
    }
    w
}

/// Whether every coordinate of a point is finite.
pub(crate) fn finite3(p: [f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_follow_mattersim() {
        let e = heading_direction(0.0);
        assert!(e[0].abs() < 1e-12 && (e[1] - 1.0).abs() < 1e-12);
        let r = heading_direction(std::f64::consts::FRAC_PI_2);
        assert!(
            (r[0] - 1.0).abs() < 1e-12 && r[1].abs() < 1e-12,
            "right turn faces +x"
        );
        assert!((heading_of(1.0, 0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
        let p = [1.5, -2.25, 3.0];
        assert_eq!(from_vec3(to_vec3(p)), p);
    }
}
