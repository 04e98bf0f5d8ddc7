//! Walls: polylines of segments owned by a rigid wall object with prescribed or force-controlled kinematics.
//!
//! A wall has a reference point P (its pivot) and an angle phi. A vertex given at p0 at the start is at
//! P + R(phi) (p0 - P0). The velocity of the wall at a point p is V + Omega x (p - P).

use crate::error::{invalid, Result};
use crate::timefn::TimeFn;

/// How a wall moves.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Velocity of the reference point and angular velocity about it, functions of time [m/s, rad/s].
    Velocity {
        vx: TimeFn,
        vy: TimeFn,
        omega: TimeFn,
    },
    /// Displacement of the reference point and rotation from the start, functions of time [m, rad].
    Position { x: TimeFn, y: TimeFn, angle: TimeFn },
    /// Force control along a unit axis: speed = clamp(gain (target - F_axis), +-max_speed) where F_axis is the
    /// force of the particles on the wall against the axis; a prescribed base velocity is added (e.g. paving).
    Servo {
        axis: [f64; 2],
        target: f64,
        gain: f64,
        max_speed: f64,
        base_vx: TimeFn,
        base_vy: TimeFn,
    },
}

impl Motion {
    pub fn fixed() -> Self {
        Motion::Velocity {
            vx: TimeFn::zero(),
            vy: TimeFn::zero(),
            omega: TimeFn::zero(),
        }
    }

    pub fn validate(&self) -> Result<()> {
        match self {
            Motion::Velocity { vx, vy, omega } => {
                vx.validate("wall vx")?;
                vy.validate("wall vy")?;
                omega.validate("wall omega")
            }
            Motion::Position { x, y, angle } => {
                x.validate("wall x")?;
                y.validate("wall y")?;
                angle.validate("wall angle")
            }
            Motion::Servo {
                axis,
                target,
                gain,
                max_speed,
                base_vx,
                base_vy,
            } => {
                let n = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
                if n.is_nan() || (n - 1.0).abs() >= 1e-9 {
                    return Err(invalid(
                        "servo axis",
                        format!("({}, {})", axis[0], axis[1]),
                        "a unit vector",
                    ));
                }
                if !target.is_finite() {
                    return Err(invalid("servo target force", target, "a finite force [N]"));
                }
                if !(gain.is_finite() && *gain > 0.0) {
                    return Err(invalid("servo gain", gain, "a finite gain > 0 [m/(s N)]"));
                }
                if !(max_speed.is_finite() && *max_speed > 0.0) {
                    return Err(invalid(
                        "servo max_speed",
                        max_speed,
                        "a finite speed > 0 [m/s]",
                    ));
                }
                base_vx.validate("servo base vx")?;
                base_vy.validate("servo base vy")
            }
        }
    }
}

/// One wall object.
#[derive(Clone, Debug)]
pub struct Wall {
    /// Vertices at the start [m] and whether the polyline is closed.
    pub vertices0: Vec<[f64; 2]>,
    pub closed: bool,
    /// Reference point (pivot) at the start.
    pub pivot0: [f64; 2],
    pub material: u32,
    pub motion: Motion,
    // state
    pub disp: [f64; 2],
    pub angle: f64,
    /// Mean velocity over the last step and angular velocity [m/s, rad/s].
    pub vel: [f64; 2],
    pub omega: f64,
    /// Force and moment (about the current reference point) of the particles on the wall [N, N m].
    pub force: [f64; 2],
    pub moment: f64,
    /// Power delivered by the wall to the particles [W] and accumulated work [J].
    pub power: f64,
    pub work: f64,
    /// Largest vertex displacement since the last neighbour build [m].
    pub(crate) moved_since_build: f64,
    pub(crate) first_segment: u32,
}

impl Wall {
    pub fn new(
        vertices: Vec<[f64; 2]>,
        closed: bool,
        pivot: Option<[f64; 2]>,
        material: u32,
        motion: Motion,
    ) -> Result<Self> {
        if vertices.len() < 2 {
            return Err(invalid(
                "wall vertices",
                vertices.len(),
                "at least 2 vertices",
            ));
        }
        if vertices.iter().flatten().any(|v| !v.is_finite()) {
            return Err(invalid(
                "wall vertices",
                "non-finite",
                "finite coordinates [m]",
            ));
        }
        for w in vertices.windows(2) {
            if w[0] == w[1] {
                return Err(invalid(
                    "wall vertices",
                    format!("({}, {}) repeated", w[0][0], w[0][1]),
                    "distinct consecutive vertices",
                ));
            }
        }
        motion.validate()?;
        let pivot0 = pivot.unwrap_or(vertices[0]);
        Ok(Self {
            vertices0: vertices,
            closed,
            pivot0,
            material,
            motion,
            disp: [0.0; 2],
            angle: 0.0,
            vel: [0.0; 2],
            omega: 0.0,
            force: [0.0; 2],
            moment: 0.0,
            power: 0.0,
            work: 0.0,
            moved_since_build: 0.0,
            first_segment: 0,
        })
    }

    pub fn n_segments(&self) -> usize {
        if self.closed {
            self.vertices0.len()
        } else {
            self.vertices0.len() - 1
        }
    }

    /// Current reference point.
    pub fn pivot(&self) -> [f64; 2] {
        [self.pivot0[0] + self.disp[0], self.pivot0[1] + self.disp[1]]
    }

    /// Current position of vertex k.
    pub fn vertex(&self, k: usize) -> [f64; 2] {
        let (s, c) = self.angle.sin_cos();
        let p = self.pivot();
        let dx = self.vertices0[k][0] - self.pivot0[0];
        let dy = self.vertices0[k][1] - self.pivot0[1];
        [p[0] + c * dx - s * dy, p[1] + s * dx + c * dy]
    }

    /// Largest distance of a vertex from the pivot (bounds the displacement due to rotation).
    fn arm(&self) -> f64 {
        self.vertices0
            .iter()
            .map(|v| ((v[0] - self.pivot0[0]).powi(2) + (v[1] - self.pivot0[1]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    }

    /// Advance the wall from t to t + dt. Returns the displacement and rotation of the step.
    pub(crate) fn advance(&mut self, t: f64, dt: f64) -> ([f64; 2], f64) {
        let (d, dphi) = match &self.motion {
            Motion::Velocity { vx, vy, omega } => (
                [vx.integral(t, t + dt), vy.integral(t, t + dt)],
                omega.integral(t, t + dt),
            ),
            Motion::Position { x, y, angle } => {
                let new = [
                    x.value(t + dt) - x.value(0.0),
                    y.value(t + dt) - y.value(0.0),
                ];
                let new_angle = angle.value(t + dt) - angle.value(0.0);
                (
                    [new[0] - self.disp[0], new[1] - self.disp[1]],
                    new_angle - self.angle,
                )
            }
            Motion::Servo {
                axis,
                target,
                gain,
                max_speed,
                base_vx,
                base_vy,
            } => {
                let f_axis = -(self.force[0] * axis[0] + self.force[1] * axis[1]);
                let speed = (gain * (target - f_axis)).clamp(-max_speed, *max_speed);
                (
                    [
                        base_vx.integral(t, t + dt) + speed * dt * axis[0],
                        base_vy.integral(t, t + dt) + speed * dt * axis[1],
                    ],
                    0.0,
                )
            }
        };
        self.disp[0] += d[0];
        self.disp[1] += d[1];
        self.angle += dphi;
        self.vel = [d[0] / dt, d[1] / dt];
        self.omega = dphi / dt;
        self.moved_since_build += (d[0] * d[0] + d[1] * d[1]).sqrt() + dphi.abs() * self.arm();
        (d, dphi)
    }

    pub fn is_static(&self) -> bool {
        match &self.motion {
            Motion::Velocity { vx, vy, omega } => vx.is_zero() && vy.is_zero() && omega.is_zero(),
            _ => false,
        }
    }
}

/// A segment as seen by the contact kernels (world coordinates, refreshed every step).
#[derive(Clone, Copy, Debug, Default)]
pub struct Segment {
    pub ax: f64,
    pub ay: f64,
    pub bx: f64,
    pub by: f64,
    pub wall: u32,
    /// Neighbouring segments of the same polyline sharing vertex a (prev) or b (next); u32::MAX if none.
    pub prev: u32,
    pub next: u32,
}

pub const NONE: u32 = u32::MAX;

/// Parameter of the closest point of segment s to p (unclamped).
#[inline(always)]
pub(crate) fn seg_param(s: &Segment, px: f64, py: f64) -> f64 {
    let ex = s.bx - s.ax;
    let ey = s.by - s.ay;
    ((px - s.ax) * ex + (py - s.ay) * ey) / (ex * ex + ey * ey)
}

/// Build the segment array of all walls.
pub(crate) fn build_segments(walls: &mut [Wall]) -> Vec<Segment> {
    let mut segs = Vec::new();
    for (w, wall) in walls.iter_mut().enumerate() {
        let first = segs.len() as u32;
        wall.first_segment = first;
        let n = wall.n_segments();
        for k in 0..n {
            let prev = if k > 0 {
                first + k as u32 - 1
            } else if wall.closed {
                first + n as u32 - 1
            } else {
                NONE
            };
            let next = if k + 1 < n {
                first + k as u32 + 1
            } else if wall.closed {
                first
            } else {
                NONE
            };
            segs.push(Segment {
                wall: w as u32,
                prev,
                next,
                ..Default::default()
            });
        }
    }
    refresh_segments(walls, &mut segs);
    segs
}

pub(crate) fn refresh_segments(walls: &[Wall], segs: &mut [Segment]) {
    for wall in walls {
        let n = wall.n_segments();
        let nv = wall.vertices0.len();
        for k in 0..n {
            let a = wall.vertex(k);
            let b = wall.vertex((k + 1) % nv);
            let s = &mut segs[wall.first_segment as usize + k];
            s.ax = a[0];
            s.ay = a[1];
            s.bx = b[0];
            s.by = b[1];
        }
    }
}
