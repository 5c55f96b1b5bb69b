//! The slow, obviously correct event-driven reference: all pairs, no cells, no delayed states, no
//! queue. It exists to check [`super::sim::Edmd`] event by event (STYLE principle 6).
//!
//! Every particle is moved to the time of every collision. For each particle the earliest
//! collision with any other particle (nearest image) is kept; after a collision the rows of the
//! two partners are recomputed from scratch, and every other row is checked against its pairs with
//! the two partners (recomputed in full if its partner was one of them). The next collision is the
//! earliest row, found by a full scan.
//!
//! Periodic images: a prediction made with the nearest image at time t_p stays right while no
//! pair's separation can change by L/2 − 1, so all rows are rebuilt from scratch before any
//! particle has moved (L/2 − 1)/2 since the last rebuild (extra rebuilds at intermediate times
//! when needed).

use glam::DVec3;

use super::collision::collide;
use super::dynamics::pair_collision_time;
use super::sim::EdmdError;
use crate::state::{minimum_image, ParticleState};

/// The all-pairs reference engine.
#[derive(Debug, Clone)]
pub struct ReferenceEdmd {
    box_length: f64,
    restitution: f64,
    x: Vec<DVec3>,
    v: Vec<DVec3>,
    displacement: Vec<f64>,
    now: f64,
    row_time: Vec<f64>,
    row_partner: Vec<usize>,
    max_displacement: f64,
    collisions: u64,
}

impl ReferenceEdmd {
    /// A reference engine at time 0 (needs L ≥ 3, like the fast engine).
    pub fn new(state: &ParticleState, restitution: f64) -> Result<Self, EdmdError> {
        let l = state.box_length;
        if l.is_nan() || l < 3.0 {
            return Err(EdmdError::BoxTooSmall { box_length: l });
        }
        let n = state.n();
        let mut r = Self {
            box_length: l,
            restitution,
            x: state.positions.clone(),
            v: state.velocities.clone(),
            displacement: vec![0.0; n],
            now: 0.0,
            row_time: vec![f64::INFINITY; n],
            row_partner: vec![usize::MAX; n],
            max_displacement: (l / 2.0 - 1.0) / 2.0,
            collisions: 0,
        };
        r.rebuild();
        Ok(r)
    }

    /// Engine time.
    pub fn time(&self) -> f64 {
        self.now
    }

    /// Collisions so far.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// The current state.
    pub fn state(&self) -> ParticleState {
        ParticleState {
            box_length: self.box_length,
            positions: self
                .x
                .iter()
                .map(|&x| crate::state::wrap_position(x, self.box_length))
                .collect(),
            velocities: self.v.clone(),
        }
    }

    fn pair_time(&self, i: usize, j: usize) -> f64 {
        let r = minimum_image(self.x[i] - self.x[j], self.box_length);
        match pair_collision_time(r, self.v[i] - self.v[j]) {
            Some(dt) => self.now + dt,
            None => f64::INFINITY,
        }
    }

    fn row(&mut self, i: usize) {
        let mut best = (f64::INFINITY, usize::MAX);
        for j in 0..self.x.len() {
            if j != i {
                let t = self.pair_time(i, j);
                if t < best.0 {
                    best = (t, j);
                }
            }
        }
        self.row_time[i] = best.0;
        self.row_partner[i] = best.1;
    }

    fn rebuild(&mut self) {
        self.displacement.iter_mut().for_each(|d| *d = 0.0);
        for i in 0..self.x.len() {
            self.row(i);
        }
    }

    fn advance_all(&mut self, t: f64) {
        let dt = t - self.now;
        for i in 0..self.x.len() {
            self.x[i] += self.v[i] * dt;
            self.displacement[i] += self.v[i].length() * dt;
        }
        self.now = t;
    }

    /// Process the next collision and return its pair (lower index first), or `None` if no pair
    /// will ever collide.
    pub fn step(&mut self) -> Option<(usize, usize)> {
        loop {
            let (i, t_next) = self.row_time.iter().enumerate().fold(
                (usize::MAX, f64::INFINITY),
                |best, (i, &t)| {
                    if t < best.1 {
                        (i, t)
                    } else {
                        best
                    }
                },
            );
            // Latest time before which no particle can exceed the displacement bound.
            let t_safe = (0..self.x.len())
                .map(|k| {
                    let speed = self.v[k].length();
                    if speed > 0.0 {
                        self.now + (self.max_displacement - self.displacement[k]) / speed
                    } else {
                        f64::INFINITY
                    }
                })
                .fold(f64::INFINITY, f64::min);
            if t_next > t_safe {
                if !t_safe.is_finite() {
                    return None;
                }
                self.advance_all(t_safe);
                self.rebuild();
                continue;
            }
            if !t_next.is_finite() {
                return None;
            }
            let j = self.row_partner[i];
            self.advance_all(t_next);
            let r = minimum_image(self.x[i] - self.x[j], self.box_length);
            let normal = r / r.length();
            let (vi, vj) = collide(self.v[i], self.v[j], normal, self.restitution);
            self.v[i] = vi;
            self.v[j] = vj;
            self.collisions += 1;
            for k in 0..self.x.len() {
                if k == i || k == j {
                    continue;
                }
                if self.row_partner[k] == i || self.row_partner[k] == j {
                    self.row(k);
                } else {
                    for m in [i, j] {
                        let t = self.pair_time(k, m);
                        if t < self.row_time[k] {
                            self.row_time[k] = t;
                            self.row_partner[k] = m;
                        }
                    }
                }
            }
            self.row(i);
            self.row(j);
            return Some((i.min(j), i.max(j)));
        }
    }
}
