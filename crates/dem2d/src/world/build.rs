//! Building a world: materials and contact laws, bodies, walls, fixities, velocities and poses (by user id).

use crate::bodies::{FIX_ROT, FIX_X, FIX_Y};
use crate::error::{invalid, Result};
use crate::material::ContactModel;
use crate::walls::{Motion, Wall};

use super::World;

impl World {
    /// Index of a material, created if new.
    pub fn material(&mut self, name: &str) -> usize {
        self.materials.material(name)
    }

    pub fn set_contact(&mut self, a: &str, b: &str, model: ContactModel) -> Result<()> {
        let ia = self.material(a);
        let ib = self.material(b);
        self.materials.set(ia, ib, model)?;
        self.forces_valid = false;
        Ok(())
    }

    /// Add a disc of radius r and areal density rho_t = rho * thickness ... given as density [kg/m^3].
    pub fn add_disc(
        &mut self,
        x: f64,
        y: f64,
        r: f64,
        density: f64,
        material: usize,
    ) -> Result<usize> {
        self.add_discs(&[(x, y, r)], density, material)
    }

    /// Add discs (x, y, r) [m] of one density and material; returns the id of the first. Every disc is checked
    /// before any is added, so a bad one leaves the world unchanged.
    pub fn add_discs(
        &mut self,
        discs: &[(f64, f64, f64)],
        density: f64,
        material: usize,
    ) -> Result<usize> {
        if !(density.is_finite() && density > 0.0) {
            return Err(invalid("density", density, "a finite density > 0 kg/m^3"));
        }
        self.check_material(material)?;
        for (i, &(x, y, r)) in discs.iter().enumerate() {
            if !(x.is_finite() && y.is_finite()) {
                return Err(invalid(
                    &format!("disc {i} position"),
                    format!("({x}, {y})"),
                    "finite coordinates [m]",
                ));
            }
            if !(r.is_finite() && r > 0.0) {
                return Err(invalid(
                    &format!("disc {i} radius"),
                    r,
                    "a finite radius > 0 m",
                ));
            }
        }
        let first = self.bodies.n_bodies();
        for &(x, y, r) in discs {
            let m = std::f64::consts::PI * r * r * density * self.settings.thickness;
            self.bodies.push_body(
                x,
                y,
                0.0,
                m,
                0.5 * m * r * r,
                material as u32,
                &[(0.0, 0.0, r)],
            );
        }
        self.forces_valid = false;
        Ok(first)
    }

    /// Add a rigid clump: pebbles (x, y, r) in its body frame about its centre of mass, with mass [kg] and polar
    /// inertia about the centre of mass [kg m^2], placed at (x, y) with angle theta.
    #[allow(clippy::too_many_arguments)]
    pub fn add_clump(
        &mut self,
        x: f64,
        y: f64,
        theta: f64,
        pebbles: &[(f64, f64, f64)],
        mass: f64,
        inertia: f64,
        material: usize,
    ) -> Result<usize> {
        if pebbles.is_empty() {
            return Err(invalid("clump pebbles", 0, "at least one pebble"));
        }
        if pebbles
            .iter()
            .any(|p| !(p.0.is_finite() && p.1.is_finite() && p.2.is_finite() && p.2 > 0.0))
        {
            return Err(invalid(
                "clump pebbles",
                "a pebble",
                "finite offsets and radii > 0 [m]",
            ));
        }
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return Err(invalid(
                "clump pose",
                format!("({x}, {y}, {theta})"),
                "finite position [m] and angle [rad]",
            ));
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(invalid("clump mass", mass, "a finite mass > 0 kg"));
        }
        if !(inertia.is_finite() && inertia > 0.0) {
            return Err(invalid(
                "clump inertia",
                inertia,
                "a finite polar inertia > 0 kg m^2",
            ));
        }
        self.check_material(material)?;
        self.bodies
            .push_body(x, y, theta, mass, inertia, material as u32, pebbles);
        self.forces_valid = false;
        Ok(self.bodies.n_bodies() - 1)
    }

    pub fn add_wall(
        &mut self,
        vertices: Vec<[f64; 2]>,
        closed: bool,
        pivot: Option<[f64; 2]>,
        material: usize,
        motion: Motion,
    ) -> Result<usize> {
        self.check_material(material)?;
        self.walls
            .push(Wall::new(vertices, closed, pivot, material as u32, motion)?);
        self.forces_valid = false;
        Ok(self.walls.len() - 1)
    }

    pub fn set_wall_motion(&mut self, wall: usize, motion: Motion) -> Result<()> {
        motion.validate()?;
        let w = self
            .walls
            .get_mut(wall)
            .ok_or_else(|| invalid("wall", wall, "an existing wall id"))?;
        w.motion = motion;
        Ok(())
    }

    pub(super) fn check_material(&self, m: usize) -> Result<()> {
        if m >= self.materials.n() {
            return Err(invalid(
                "material",
                m,
                &format!("an existing material id (0..{})", self.materials.n()),
            ));
        }
        Ok(())
    }

    pub(super) fn check_body(&self, b: usize) -> Result<()> {
        if b >= self.bodies.n_bodies() {
            return Err(invalid(
                "body",
                b,
                &format!("an existing body id (0..{})", self.bodies.n_bodies()),
            ));
        }
        Ok(())
    }

    /// Fix degrees of freedom (bits FIX_X, FIX_Y, FIX_ROT) at prescribed velocities.
    pub fn set_fixity(&mut self, b: usize, flags: u8, vx: f64, vy: f64, w: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(vx.is_finite() && vy.is_finite() && w.is_finite()) {
            return Err(invalid(
                "prescribed velocity",
                format!("({vx}, {vy}, {w})"),
                "finite values",
            ));
        }
        self.bodies.state[b].fix = flags & (FIX_X | FIX_Y | FIX_ROT);
        self.bodies.fix_vx[b] = vx;
        self.bodies.fix_vy[b] = vy;
        self.bodies.fix_w[b] = w;
        if flags & FIX_X != 0 {
            self.bodies.state[b].vx = vx;
        }
        if flags & FIX_Y != 0 {
            self.bodies.state[b].vy = vy;
        }
        if flags & FIX_ROT != 0 {
            self.bodies.state[b].w = w;
        }
        self.sync_elems_of(b);
        self.forces_valid = false;
        Ok(())
    }

    pub fn set_velocity(&mut self, b: usize, vx: f64, vy: f64, w: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(vx.is_finite() && vy.is_finite() && w.is_finite()) {
            return Err(invalid(
                "velocity",
                format!("({vx}, {vy}, {w})"),
                "finite values",
            ));
        }
        self.bodies.state[b].vx = vx;
        self.bodies.state[b].vy = vy;
        self.bodies.state[b].w = w;
        self.sync_elems_of(b);
        Ok(())
    }

    pub fn set_pose(&mut self, b: usize, x: f64, y: f64, theta: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return Err(invalid(
                "pose",
                format!("({x}, {y}, {theta})"),
                "finite values",
            ));
        }
        self.bodies.state[b].x = x;
        self.bodies.state[b].y = y;
        self.bodies.state[b].theta = theta;
        self.sync_elems_of(b);
        self.forces_valid = false;
        Ok(())
    }

    pub fn set_local_damping(&mut self, b: usize, alpha: f64) -> Result<()> {
        self.check_body(b)?;
        let b = self.bodies.stored_index(b);
        if !(alpha.is_finite() && (0.0..1.0).contains(&alpha)) {
            return Err(invalid("local damping", alpha, "a coefficient in [0, 1)"));
        }
        self.bodies.local_damping[b] = alpha;
        self.bodies.damped |= alpha > 0.0;
        Ok(())
    }

    pub(super) fn sync_elems_of(&mut self, b: usize) {
        let bs = &mut self.bodies;
        let (s, c) = bs.state[b].theta.sin_cos();
        let m = bs.contact_mass(b);
        for e in bs.elems_of(b) {
            let ox = c * bs.local_x[e] - s * bs.local_y[e];
            let oy = s * bs.local_x[e] + c * bs.local_y[e];
            let el = &mut bs.elems[e];
            el.x = bs.state[b].x + ox;
            el.y = bs.state[b].y + oy;
            el.vx = bs.state[b].vx - bs.state[b].w * oy;
            el.vy = bs.state[b].vy + bs.state[b].w * ox;
            el.w = bs.state[b].w;
            el.m = m;
        }
    }
}
