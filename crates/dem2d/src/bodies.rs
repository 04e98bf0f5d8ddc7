//! Bodies (discs and rigid clumps) in struct-of-arrays form, and their contact elements.
//!
//! A disc is a body with one element at its centre. A clump is a body with several elements (pebbles) at fixed
//! body-frame offsets. The contact kernels only see elements; forces are reduced to bodies afterwards.

/// Fixity bits: a fixed degree of freedom keeps its prescribed velocity and ignores forces.
pub const FIX_X: u8 = 1;
pub const FIX_Y: u8 = 2;
pub const FIX_ROT: u8 = 4;

/// Kinematic state of one contact element, packed in one cache line for the contact loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub struct Elem {
    pub x: f64,
    pub y: f64,
    /// Velocity of the element centre [m/s].
    pub vx: f64,
    pub vy: f64,
    /// Angular velocity of the owning body [rad/s].
    pub w: f64,
    pub r: f64,
    /// Mass of the owning body [kg] (infinite for a body fixed in translation).
    pub m: f64,
    pub body: u32,
    pub material: u32,
}

impl Elem {
    /// Take the position and velocity of the disc this element is.
    #[inline(always)]
    pub(crate) fn follow_disc(&mut self, st: &BodyState) {
        self.x = st.x;
        self.y = st.y;
        self.vx = st.vx;
        self.vy = st.vy;
        self.w = st.w;
    }
}

/// Hot state of one body, packed for the integration sweep.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct BodyState {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub vx: f64,
    pub vy: f64,
    pub w: f64,
    /// Force and moment of the last evaluation [N, N m] (contacts + walls + gravity + local damping).
    pub fx: f64,
    pub fy: f64,
    pub torque: f64,
    /// Half-step kick factors dt/2 / m and dt/2 / I (derived, refreshed at each run).
    pub dtfm: f64,
    pub dtfi: f64,
    pub fix: u8,
    /// A disc: one element at the centre of mass.
    pub disc: bool,
}

/// All bodies and elements of a world.
#[derive(Clone, Debug, Default)]
pub struct BodySet {
    pub state: Vec<BodyState>,
    pub mass: Vec<f64>,
    pub inertia: Vec<f64>,
    /// Prescribed velocities for fixed degrees of freedom.
    pub fix_vx: Vec<f64>,
    pub fix_vy: Vec<f64>,
    pub fix_w: Vec<f64>,
    /// Local (Cundall) damping coefficient per body (default 0).
    pub local_damping: Vec<f64>,
    pub material: Vec<u32>,
    /// Elements of body b are elem_start[b]..elem_start[b+1].
    pub elem_start: Vec<u32>,
    // element data
    pub elems: Vec<Elem>,
    /// Body-frame offset of each element from the body centre of mass [m].
    pub local_x: Vec<f64>,
    pub local_y: Vec<f64>,
    /// Bodies are stored in a spatial order (see `World::sort_bodies`): the id a user knows of each stored body,
    /// and the stored index of each id.
    pub user_id: Vec<u32>,
    pub stored: Vec<u32>,
    /// Number of clumps, and whether any body has local damping (both select the fast disc-only sweep).
    pub n_clumps: usize,
    pub damped: bool,
}

impl BodySet {
    pub fn n_bodies(&self) -> usize {
        self.state.len()
    }
    pub fn n_elems(&self) -> usize {
        self.elems.len()
    }
    pub fn is_clump(&self, b: usize) -> bool {
        !self.state[b].disc
    }

    /// Add one body with its elements (offsets in the body frame at theta = 0).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push_body(
        &mut self,
        x: f64,
        y: f64,
        theta: f64,
        mass: f64,
        inertia: f64,
        material: u32,
        pebbles: &[(f64, f64, f64)],
    ) {
        if self.elem_start.is_empty() {
            self.elem_start.push(0);
        }
        let b = self.state.len() as u32;
        // a new body is stored last and gets the next id
        self.user_id.push(b);
        self.stored.push(b);
        let disc = pebbles.len() == 1 && pebbles[0].0 == 0.0 && pebbles[0].1 == 0.0;
        self.state.push(BodyState {
            x,
            y,
            theta,
            disc,
            ..Default::default()
        });
        self.n_clumps += usize::from(!disc);
        self.mass.push(mass);
        self.inertia.push(inertia);
        self.fix_vx.push(0.0);
        self.fix_vy.push(0.0);
        self.fix_w.push(0.0);
        self.local_damping.push(0.0);
        self.material.push(material);
        let (s, c) = theta.sin_cos();
        for &(lx, ly, r) in pebbles {
            self.local_x.push(lx);
            self.local_y.push(ly);
            self.elems.push(Elem {
                x: x + c * lx - s * ly,
                y: y + s * lx + c * ly,
                r,
                m: mass,
                body: b,
                material,
                ..Default::default()
            });
        }
        self.elem_start.push(self.elems.len() as u32);
    }

    pub(crate) fn update_kick_factors(&mut self, dt: f64) {
        let dtf = 0.5 * dt;
        for (b, st) in self.state.iter_mut().enumerate() {
            st.dtfm = dtf / self.mass[b];
            st.dtfi = if st.disc {
                // as LAMMPS fix nve/sphere disc: (dtf / 0.5) / (r^2 m), the same value as dtf / I
                let r = self.elems[self.elem_start[b] as usize].r;
                (dtf / 0.5) / (r * r * self.mass[b])
            } else {
                dtf / self.inertia[b]
            };
        }
    }

    /// Store the bodies in the order `order` (stored indices, a permutation). Returns the new index of every
    /// element.
    pub(crate) fn permute(&mut self, order: &[usize]) -> Vec<u32> {
        fn take<T: Copy>(v: &[T], order: &[usize]) -> Vec<T> {
            order.iter().map(|&o| v[o]).collect()
        }
        let ne = self.elems.len();
        let mut elem_map = vec![0u32; ne];
        let (mut elems, mut lx, mut ly) = (
            Vec::with_capacity(ne),
            Vec::with_capacity(ne),
            Vec::with_capacity(ne),
        );
        let mut elem_start = Vec::with_capacity(order.len() + 1);
        elem_start.push(0u32);
        for (nb, &ob) in order.iter().enumerate() {
            for e in self.elems_of(ob) {
                elem_map[e] = elems.len() as u32;
                elems.push(Elem {
                    body: nb as u32,
                    ..self.elems[e]
                });
                lx.push(self.local_x[e]);
                ly.push(self.local_y[e]);
            }
            elem_start.push(elems.len() as u32);
        }
        (self.elems, self.local_x, self.local_y, self.elem_start) = (elems, lx, ly, elem_start);
        self.state = take(&self.state, order);
        for v in [
            &mut self.mass,
            &mut self.inertia,
            &mut self.fix_vx,
            &mut self.fix_vy,
            &mut self.fix_w,
            &mut self.local_damping,
        ] {
            *v = take(v, order);
        }
        self.material = take(&self.material, order);
        self.user_id = take(&self.user_id, order);
        for (k, &u) in self.user_id.iter().enumerate() {
            self.stored[u as usize] = k as u32;
        }
        elem_map
    }

    /// Stored index of the body a user knows as `id` (which must exist).
    #[inline]
    pub fn stored_index(&self, id: usize) -> usize {
        self.stored[id] as usize
    }

    /// Stored indices in the order of user ids.
    pub fn in_user_order(&self) -> impl Iterator<Item = usize> + '_ {
        self.stored.iter().map(|&s| s as usize)
    }

    /// Mass seen by contacts (`contact::effective_mass`): infinite when translation is fixed in both directions,
    /// as no force moves the body; else its mass, the mass of the direction still free when one is fixed.
    pub(crate) fn contact_mass(&self, b: usize) -> f64 {
        if self.state[b].fix & (FIX_X | FIX_Y) == (FIX_X | FIX_Y) {
            f64::INFINITY
        } else {
            self.mass[b]
        }
    }

    /// The elements of body b (a range of element indices).
    #[inline(always)]
    pub fn elems_of(&self, b: usize) -> std::ops::Range<usize> {
        self.elem_start[b] as usize..self.elem_start[b + 1] as usize
    }
}
