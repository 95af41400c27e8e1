//! A pinhole camera, and the 3/4 view that frames a bounding box.

use boxwood::{Aabb, Ray, Vec3};

/// A pinhole camera: an eye and the image plane's axes at unit distance along the view.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    eye: Vec3,
    forward: Vec3,
    /// Half the image plane's width at unit distance, along the camera's right.
    right: Vec3,
    /// Half the image plane's height at unit distance, along the camera's up.
    up: Vec3,
}

/// Vertical field of view of the framed view, in degrees.
const VFOV_DEG: f32 = 40.0;
/// Where the framed view looks from: azimuth from +z towards +x and elevation above the ground, degrees.
pub(super) const AZIMUTH_DEG: f32 = 145.0;
const ELEVATION_DEG: f32 = 13.0;
/// Fraction of the half-frame the box may fill, leaving a margin around it.
const FILL: f32 = 0.85;

impl Camera {
    /// A camera at `eye` looking at `target`, `y` up, with a vertical field of view of `vfov_deg` and
    /// `aspect` = width / height.
    pub fn look_at(eye: Vec3, target: Vec3, vfov_deg: f32, aspect: f32) -> Self {
        let forward = (target - eye).normalize();
        let (right, up) = basis(forward);
        let half_h = (vfov_deg.to_radians() * 0.5).tan();
        Self {
            eye,
            forward,
            right: right * half_h * aspect,
            up: up * half_h,
        }
    }

    /// A 3/4 view from slightly above that keeps every corner of `bounds` inside the frame, looking at
    /// its centre.
    pub fn frame(bounds: &Aabb, aspect: f32) -> Self {
        let (az, el) = (AZIMUTH_DEG.to_radians(), ELEVATION_DEG.to_radians());
        let back = Vec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
        let target = bounds.centroid();
        let (right, up) = basis(-back);
        let tan_v = (VFOV_DEG.to_radians() * 0.5).tan() * FILL;
        let tan_h = tan_v * aspect;
        // For each corner at offset (x, y, z) in camera axes (z towards the eye), an eye at distance d
        // sees it at |x| / (d - z) of the half-frame: solve for the smallest d that fits all of them.
        let mut distance = 0.0f32;
        for i in 0..8 {
            let corner = Vec3::new(
                if i & 1 == 0 {
                    bounds.min.x
                } else {
                    bounds.max.x
                },
                if i & 2 == 0 {
                    bounds.min.y
                } else {
                    bounds.max.y
                },
                if i & 4 == 0 {
                    bounds.min.z
                } else {
                    bounds.max.z
                },
            );
            let o = corner - target;
            let z = o.dot(back);
            distance = distance
                .max(z + o.dot(right).abs() / tan_h)
                .max(z + o.dot(up).abs() / tan_v);
        }
        // A flat or point-like mesh still needs the eye somewhere in front of it.
        let distance = distance.max(bounds.extent().length() * 0.5).max(1e-3);
        Self::look_at(target + back * distance, target, VFOV_DEG, aspect)
    }

    /// The ray through image point `(x, y)`, both in `[0, 1]`, `(0, 0)` the top-left corner.
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        let dir = self.forward + self.right * (2.0 * x - 1.0) + self.up * (1.0 - 2.0 * y);
        Ray::new(self.eye, dir.normalize())
    }
}

/// Right and up unit vectors for a view direction, with `y` as the world's up (`z` when looking straight
/// up or down).
fn basis(forward: Vec3) -> (Vec3, Vec3) {
    let world_up = if forward.cross(Vec3::Y).length_squared() < 1e-8 {
        Vec3::Z
    } else {
        Vec3::Y
    };
    let right = forward.cross(world_up).normalize();
    (right, right.cross(forward))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_hits_the_look_at_point() {
        let target = Vec3::new(1.0, 2.0, 3.0);
        let cam = Camera::look_at(Vec3::new(5.0, 4.0, -2.0), target, 40.0, 4.0 / 3.0);
        let ray = cam.ray(0.5, 0.5);
        let t = (target - ray.origin).length();
        assert!((ray.at(t) - target).length() < 1e-5);
    }

    #[test]
    fn image_axes_point_right_and_up() {
        let cam = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 40.0, 1.0);
        // Looking down -z with y up, +x is to the right.
        assert!(cam.ray(1.0, 0.5).direction.x > 0.0);
        assert!(cam.ray(0.5, 0.0).direction.y > 0.0);
    }

    #[test]
    fn framed_box_is_in_view() {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, -3.0), Vec3::new(2.0, 1.0, 1.0));
        let cam = Camera::frame(&b, 4.0 / 3.0);
        let centre = cam.ray(0.5, 0.5);
        let t = (b.centroid() - centre.origin).length();
        assert!((centre.at(t) - b.centroid()).length() < 1e-4);
        assert!(cam.eye.y > b.centroid().y, "looks from above");
        // Every corner projects inside the frame: its direction's camera-space slope is within the fov.
        for corner in [b.min, b.max, Vec3::new(b.min.x, b.max.y, b.max.z)] {
            let d = (corner - cam.eye).normalize();
            let f = cam.forward;
            let x = d.dot(cam.right.normalize()) / d.dot(f) / cam.right.length();
            let y = d.dot(cam.up.normalize()) / d.dot(f) / cam.up.length();
            assert!(x.abs() < 1.0 && y.abs() < 1.0, "{corner} at {x}, {y}");
        }
    }
}
