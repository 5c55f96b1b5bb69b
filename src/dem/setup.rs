//! What the two soft-sphere engines (dem-cpu, dem-gpu) fix when they are made, held once for
//! both: the contact law and its calibration, the time step, the skin, the rescaling, and the
//! parameter blocks their kernels read ([`RunSetup`], from [`run_parameters`]), and the initial
//! position buffer ([`initial_positions`]).

use crate::dem::calibration::{calibrate, contact_time_for_softness, Calibration};
use crate::dem::config::{auto_skin, DemConfig};
use crate::dem::contact_law::{SpringDashpot, DIAMETER, M_EFF};
use crate::dem::error::DemError;
use crate::dem::params::{GridParams, SimParams};
use crate::dem::real::{from_dvec3, wrap1, Real, Vec4};
use crate::state::ParticleState;

/// The settings of one soft-sphere run that both engines share, in f64 and as the kernels'
/// parameter blocks in precision `R`. Read through `DemCpu::setup` or `DemGpu::setup`.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSetup<R> {
    /// The integer parameter block.
    pub grid: GridParams,
    /// The float parameter block.
    pub sim: SimParams<R>,
    /// The contact law in use.
    pub law: SpringDashpot,
    /// The time step.
    pub dt: f64,
    /// The neighbour-list skin (units of d).
    pub skin: f64,
    /// The temperature velocities are rescaled to at each check (when `rescale`).
    pub t0: f64,
    /// Whether each check rescales the velocities to `t0`.
    pub rescale: bool,
    /// Steps between checks (reductions, NaN and overlap checks, rescaling).
    pub check_every: u64,
    /// Steps between rescales (when `rescale`): a check rescales where
    /// [`crate::dem::rescaling::rescales_at`] says; 1 rescales at every check.
    pub rescale_every: u64,
    /// The calibration, when the setup was made from a [`DemConfig`].
    pub calibration: Option<Calibration>,
}

impl<R: Real> RunSetup<R> {
    /// The setup of `state` with the calibrated law of `config`: t_c from the softness at the
    /// state's φ and T0, γ calibrated in precision `R`, the skin given or [`auto_skin`]'s.
    pub fn calibrated(state: &ParticleState, config: &DemConfig) -> Result<Self, DemError> {
        if !(config.softness > 0.0 && config.softness.is_finite()) {
            return Err(DemError::NonPositive {
                option: "--softness",
                value: config.softness,
            });
        }
        let t_c = contact_time_for_softness(config.softness, state.phi(), config.t0);
        let calibration = calibrate::<R>(config.e, t_c, config.steps_per_contact)?;
        let density = state.n() as f64 / state.box_length.powi(3);
        let skin = config
            .skin
            .unwrap_or_else(|| auto_skin(calibration.dt, density, config.t0));
        let mut setup = Self::with_law(state, calibration.law(), calibration.dt, skin)?;
        setup.calibration = Some(calibration);
        setup.set_rescaling(config.rescale, config.t0);
        setup.check_every = config.check_every.max(1);
        setup.rescale_every = crate::dem::rescaling::rescale_interval(
            config.e,
            config.softness,
            config.steps_per_contact,
            setup.check_every,
        );
        Ok(setup)
    }

    /// The setup of `state` with an explicit law, time step and skin (tests, and `--from`
    /// restarts that carry their own law): no calibration, no rescaling, T0 the state's
    /// temperature, a check every 10 steps.
    pub fn with_law(
        state: &ParticleState,
        law: SpringDashpot,
        dt: f64,
        skin: f64,
    ) -> Result<Self, DemError> {
        let (grid, sim) = run_parameters::<R>(state, law, dt, skin)?;
        Ok(Self {
            grid,
            sim,
            law,
            dt,
            skin,
            t0: state.temperature(),
            rescale: false,
            check_every: 10,
            rescale_every: 1,
            calibration: None,
        })
    }

    /// Whether the check at step `step` rescales (rescaling on and the interval due).
    pub fn rescales_at(&self, step: u64) -> bool {
        self.rescale
            && crate::dem::rescaling::rescales_at(step, self.rescale_every, self.check_every)
    }

    /// Turn rescaling to `t0` at each check on or off (`sim.t0` follows).
    pub fn set_rescaling(&mut self, on: bool, t0: f64) {
        self.rescale = on;
        self.t0 = t0;
        self.sim.t0 = R::from_f64(t0);
    }
}

/// The parameter blocks of a run of `state` with `law`, time step `dt` and neighbour-list `skin`:
/// the cell grid (cells of side ≥ d + skin), the stencil, the initial list capacity (twice the
/// expected neighbour count plus 16), and the float constants. Shared by dem-cpu and dem-gpu, so
/// both engines bin, list and integrate with the same numbers.
pub fn run_parameters<R: Real>(
    state: &ParticleState,
    law: SpringDashpot,
    dt: f64,
    skin: f64,
) -> Result<(GridParams, SimParams<R>), DemError> {
    if !(skin > 0.0 && skin.is_finite()) {
        return Err(DemError::NonPositive {
            option: "skin",
            value: skin,
        });
    }
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(DemError::NonPositive {
            option: "--steps-per-contact",
            value: dt,
        });
    }
    let l = state.box_length;
    let list_radius = DIAMETER + skin;
    if l < 2.0 * list_radius {
        return Err(DemError::BoxTooSmall {
            box_length: l,
            list_radius,
        });
    }
    let n = state.n();
    let cells_per_side = cells_per_side(l, list_radius, n);
    let n_cells = cells_per_side.pow(3);
    let (stencil_start, stencil_width) = if cells_per_side >= 3 {
        (cells_per_side - 1, 3)
    } else {
        (0, cells_per_side)
    };
    let max_neighbours = max_neighbours(n, l, list_radius);
    let grid = GridParams {
        n: n as u32,
        cells_per_side,
        n_cells,
        max_neighbours,
        stencil_start,
        stencil_width,
        replicas: 1,
        _pad1: 0,
    };
    let sim = SimParams {
        box_length: R::from_f64(l),
        half_box_length: R::from_f64(0.5 * l),
        inv_cell_side: R::from_f64(cells_per_side as f64 / l),
        dt: R::from_f64(dt),
        half_dt: R::from_f64(0.5 * dt),
        diameter: R::from_f64(DIAMETER),
        list_radius_sq: R::from_f64(list_radius * list_radius),
        k: R::from_f64(law.k),
        gamma_m_eff: R::from_f64(law.gamma * M_EFF),
        rebuild_displacement_sq: R::from_f64(0.25 * skin * skin),
        t0: R::from_f64(state.temperature()),
        _pad2: R::ZERO,
    };
    Ok((grid, sim))
}

/// The positions of `state` in precision `R`, wrapped into [0, L)³ (the engines' initial
/// position buffer, in the state's particle order).
pub fn initial_positions<R: Real>(state: &ParticleState, sim: &SimParams<R>) -> Vec<Vec4<R>> {
    let l = state.box_length;
    // Wrap in f64 first (a `--from` dump may hold unwrapped positions), then again in R (a
    // coordinate just below L can round to L).
    state
        .positions
        .iter()
        .map(|&x| {
            let p = from_dvec3::<R>(crate::state::wrap_position(x, l));
            let l_r = sim.box_length;
            [
                wrap1(p[0], l_r),
                wrap1(p[1], l_r),
                wrap1(p[2], l_r),
                R::ZERO,
            ]
        })
        .collect()
}

/// Cells per side of the contact search's grid for `n` particles in a box of side `l`: the one
/// rule of [`crate::cells`] (cells of side ≥ the list radius d + skin, at most k·N cells, so a
/// dilute box costs O(N); at most 2^24 cells, 256 per side, which keeps a batch's cell arrays
/// within a device's storage-binding limits: N = 10⁶ at φ = 0.05 needs 4.7·10⁶). Fewer than 3
/// per side are searched whole (`stencil_width`). The admission (`engine::admission`) and
/// dem-gpu's cost model (`bench::gpu_cost`) count it from here.
pub fn cells_per_side(l: f64, list_radius: f64, n: usize) -> u32 {
    crate::cells::cells_per_side(l, list_radius, n, 256)
}

/// Neighbour-list slots per particle for `n` particles in a box of side `l`: twice the expected
/// number within the list radius, plus 16 (the fluctuations of a dilute gas). The lists hold
/// three u32 per slot; the admission (`engine::admission`) counts them from here.
pub fn max_neighbours(n: usize, l: f64, list_radius: f64) -> u32 {
    let density = n as f64 / l.powi(3);
    let expected = density * 4.0 / 3.0 * std::f64::consts::PI * list_radius.powi(3);
    (2.0 * expected).ceil() as u32 + 16
}
