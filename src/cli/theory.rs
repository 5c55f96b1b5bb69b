//! `granhcs-gpu theory`: transport coefficients, critical lengths and growth rates of the
//! kinetic theory (docs/theory.md) over grids of e and φ, as a table, CSV or JSON (docs/output-contract.md), and
//! optionally the figure of L_vortex/d and L_cluster/d against φ.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde::Serialize;

use crate::cli::args::{check_output_file, fixed, parse_list, parse_number};
use crate::error::InputError;
use crate::ranges::{check_phi, check_restitution};
use crate::theory::measured::{evaluate_measured, zeta_scale, ZetaScope};
use crate::theory::stability::ZETA_U;
use crate::theory::{evaluate, haff, plot, Coefficients, Sonine};

/// The most output rows (points, or points × wavenumbers) one call may produce: beyond this a
/// typo in a range is likelier than intent, and the output would not be readable anyway.
pub const MAX_ROWS: usize = 1_000_000;

/// Options of `theory`.
#[derive(Debug, clap::Args)]
pub struct TheoryArgs {
    /// Restitution coefficient(s) e, dimensionless, each in (0, 1]: a value, a comma list or
    /// start:stop:step. The default is the paper's Figs. 3–4.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "0.25,0.4",
        allow_hyphen_values = true
    )]
    pub e: String,

    /// Solids fraction(s) φ = πnd³/6, dimensionless, each in (0, 0.494) (warning above 0.3): a
    /// value, a comma list or start:stop:step. The default is the paper's range.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "0.05:0.15:0.05",
        allow_hyphen_values = true
    )]
    pub phi: String,

    /// Sonine approximation of the transport coefficients: standard (Garzó & Dufty 1999),
    /// modified (Garzó, Santos & Montanero 2007) or both.
    #[arg(long, value_enum, default_value_t = SonineChoice::Both)]
    pub sonine: SonineChoice,

    /// Output format on stdout: a human-readable table, CSV with a header, or a JSON array of
    /// objects (keys e, phi, sonine, chi, a2, zeta0, eta, kappa, mu, cp, g, l_vortex, l_cluster,
    /// haff_rate, then extras; lengths in units of d, null where stable at every L or, for
    /// l_cluster, where heat_mode_ill_posed is true; haff_rate is −d ln T/d(cpp)).
    #[arg(long, value_enum, default_value_t = Format::Table)]
    pub format: Format,

    /// Wavenumbers at which to report growth rates, in units of 2π/L (e.g. 1,2,3; each > 0): adds
    /// k (in 1/d), s_transverse and the three longitudinal eigenvalues s_longitudinal, as growth
    /// rates per collision per particle. Needs --l-over-d [default: none].
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub k: Option<String>,

    /// Box length L in units of the particle diameter d (> 0), for --k [default: none].
    #[arg(long, value_name = "X", allow_hyphen_values = true)]
    pub l_over_d: Option<String>,

    /// Measured cooling rate(s) R = −d ln T/d(cpp) (each > 0; a value, a comma list or
    /// start:stop:step): every point is evaluated once per R with ζ₀* scaled by R/haff_rate(e)
    /// (docs/theory-measured-zeta.md); rows gain cooling_rate, zeta_scale and zeta_scope, and
    /// haff_rate stays the theory's [default: the theory's own rate].
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub cooling_rate: Option<String>,

    /// Where the scaled ζ₀* of --cooling-rate enters: everywhere (the stability conditions and
    /// the transport coefficients η*, κ*, μ*) or stability (the critical lengths and growth
    /// rates only). Needs --cooling-rate.
    #[arg(long, value_enum)]
    pub zeta_scope: Option<ZetaScopeChoice>,

    /// Draw L_vortex/d and L_cluster/d against φ (from the smallest to the largest --phi) for each
    /// e and variant into FILE.svg or FILE.png; its folder must exist [default: no figure].
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// `--sonine`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SonineChoice {
    /// The standard first Sonine approximation.
    Standard,
    /// The modified first Sonine approximation.
    Modified,
    /// Both, standard first.
    Both,
}

impl SonineChoice {
    /// The variants this choice stands for.
    pub fn variants(self) -> Vec<Sonine> {
        match self {
            SonineChoice::Standard => vec![Sonine::Standard],
            SonineChoice::Modified => vec![Sonine::Modified],
            SonineChoice::Both => Sonine::ALL.to_vec(),
        }
    }
}

/// `--zeta-scope`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ZetaScopeChoice {
    /// Stability conditions and transport coefficients (the default).
    Everywhere,
    /// Stability conditions only.
    Stability,
}

impl ZetaScopeChoice {
    /// The theory's scope.
    pub fn scope(self) -> ZetaScope {
        match self {
            ZetaScopeChoice::Everywhere => ZetaScope::Everywhere,
            ZetaScopeChoice::Stability => ZetaScope::Stability,
        }
    }
}

/// `--format`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Aligned columns and the paper's statements.
    Table,
    /// Comma-separated values with a header of the JSON keys.
    Csv,
    /// A JSON array of objects.
    Json,
}

/// One eigenvalue, per collision per particle.
#[derive(Debug, Clone, Copy, Serialize)]
struct Eigen {
    re: f64,
    im: f64,
}

/// Growth rates at one wavenumber.
#[derive(Debug, Clone, Serialize)]
struct Growth {
    /// The wavenumber in units of 2π/L, as given.
    kl_over_2pi: f64,
    /// The wavenumber in 1/d.
    k: f64,
    s_transverse: f64,
    s_longitudinal: [Eigen; 3],
}

/// One output row: the docs/output-contract.md contract keys first, in order, then extras.
#[derive(Debug, Clone, Serialize)]
struct Row {
    e: f64,
    phi: f64,
    sonine: &'static str,
    chi: f64,
    a2: f64,
    zeta0: f64,
    eta: f64,
    kappa: f64,
    mu: f64,
    cp: f64,
    g: f64,
    l_vortex: Option<f64>,
    l_cluster: Option<f64>,
    haff_rate: f64,
    // Extras.
    /// The cooling rate −d ln T/d(cpp) the row was evaluated with: haff_rate unless
    /// --cooling-rate gave a measured one.
    cooling_rate: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    zeta_scale: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    zeta_scope: Option<&'static str>,
    dlnt_dcpp: f64,
    dlnchi_dphi: f64,
    p_star: f64,
    nu_eta: f64,
    nu_kappa: f64,
    eta_k: f64,
    gamma: f64,
    kappa_k: f64,
    mu_k: f64,
    /// The ζ_U used in the longitudinal growth rates (0: GD99's value is not implemented).
    zeta_u: f64,
    first_instability: Option<&'static str>,
    /// κ*C_p ≤ μ*: negative effective heat diffusivity, no critical length (see
    /// [`Coefficients::heat_mode_ill_posed`]).
    heat_mode_ill_posed: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    l_over_d: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    growth_rates: Option<Vec<Growth>>,
}

impl Row {
    fn new(c: &Coefficients, growth: Option<(f64, &[f64])>, scope: Option<ZetaScope>) -> Self {
        let growth_rates = growth.map(|(l, ks)| {
            let h = c.hydro();
            ks.iter()
                .map(|&m| {
                    let k = m * 2.0 * std::f64::consts::PI / l;
                    Growth {
                        kl_over_2pi: m,
                        k,
                        s_transverse: h.s_transverse_per_cpp(k),
                        s_longitudinal: h
                            .s_longitudinal_per_cpp(k)
                            .map(|z| Eigen { re: z.re, im: z.im }),
                    }
                })
                .collect()
        });
        Row {
            e: c.e,
            phi: c.phi,
            sonine: c.sonine.name(),
            chi: c.chi,
            a2: c.a2,
            zeta0: c.zeta0,
            eta: c.transport.eta,
            kappa: c.transport.kappa,
            mu: c.transport.mu,
            cp: c.cp,
            g: c.g,
            l_vortex: c.l_vortex,
            l_cluster: c.l_cluster,
            // The theory's own rate whatever ζ₀* the row used (the contract's meaning).
            haff_rate: haff::haff_rate(c.e),
            cooling_rate: c.haff_rate(),
            zeta_scale: scope.map(|_| zeta_scale(c.e, c.haff_rate())),
            zeta_scope: scope.map(ZetaScope::name),
            dlnt_dcpp: haff::dlnt_dcpp(c.e),
            dlnchi_dphi: c.dlnchi_dphi,
            p_star: c.p_star,
            nu_eta: c.nu_eta,
            nu_kappa: c.nu_kappa,
            eta_k: c.transport.eta_k,
            gamma: c.transport.gamma,
            kappa_k: c.transport.kappa_k,
            mu_k: c.transport.mu_k,
            zeta_u: ZETA_U,
            first_instability: c.first_instability(),
            heat_mode_ill_posed: c.heat_mode_ill_posed(),
            l_over_d: growth.map(|(l, _)| l),
            growth_rates,
        }
    }
}

/// The validated options.
struct Inputs {
    es: Vec<f64>,
    phis: Vec<f64>,
    variants: Vec<Sonine>,
    growth: Option<(f64, Vec<f64>)>,
    /// The measured cooling rates and where they enter (`None`: the plain theory).
    cooling: Option<(Vec<f64>, ZetaScope)>,
}

/// Round list values to 12 significant digits, so that a range's 0.15000000000000002 is the
/// 0.15 the user meant (in the output and in the computation alike).
fn tidy(values: Vec<f64>) -> Vec<f64> {
    values
        .into_iter()
        .map(|x| format!("{x:.11e}").parse().unwrap_or(x))
        .collect()
}

/// Refuse `count` values of `option` (`what` they are) at `rows` points when together they give
/// more than [`MAX_ROWS`] `gives`.
fn at_most_max_rows(
    option: &str,
    count: usize,
    what: &str,
    rows: usize,
    gives: &str,
) -> Result<(), InputError> {
    if count * rows > MAX_ROWS {
        return Err(InputError::new(
            option,
            format!("{count} {what} at {rows} points give more than {MAX_ROWS} {gives}: use fewer"),
        ));
    }
    Ok(())
}

fn validate(args: &TheoryArgs) -> Result<(Inputs, Vec<String>), InputError> {
    let es = tidy(parse_list("--e", &args.e)?);
    check_restitution("--e", &es)?;
    let phis = tidy(parse_list("--phi", &args.phi)?);
    let warnings = check_phi("--phi", &phis)?;
    let rows = es.len() * phis.len() * args.sonine.variants().len();
    if rows > MAX_ROWS {
        return Err(InputError::new(
            "--e",
            format!("--e and --phi give {rows} points, more than {MAX_ROWS}: use fewer values"),
        ));
    }
    let growth = match (&args.k, &args.l_over_d) {
        (Some(k), Some(l)) => {
            let ks = parse_list("--k", k)?;
            if let Some(bad) = ks.iter().find(|&&m| m <= 0.0) {
                return Err(InputError::new(
                    "--k",
                    format!("wavenumber {bad} (in units of 2π/L) must be positive"),
                ));
            }
            let l = parse_number("--l-over-d", l)?;
            if l <= 0.0 {
                return Err(InputError::new(
                    "--l-over-d",
                    format!("box length {l} (in units of d) must be positive"),
                ));
            }
            at_most_max_rows("--k", ks.len(), "wavenumbers", rows, "growth rates")?;
            Some((l, ks))
        }
        (None, None) => None,
        (Some(_), None) => {
            return Err(InputError::new(
                "--k",
                "needs --l-over-d (the box length L/d that sets the unit 2π/L)",
            ))
        }
        (None, Some(_)) => {
            return Err(InputError::new(
                "--l-over-d",
                "is only used with --k (wavenumbers in units of 2π/L)",
            ))
        }
    };
    let cooling = match (&args.cooling_rate, args.zeta_scope) {
        (Some(list), scope) => {
            let rates = tidy(parse_list("--cooling-rate", list)?);
            if let Some(bad) = rates.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
                return Err(InputError::new(
                    "--cooling-rate",
                    format!("cooling rate {bad} per cpp must be a positive number"),
                ));
            }
            at_most_max_rows("--cooling-rate", rates.len(), "rates", rows, "rows")?;
            if args.plot.is_some() {
                return Err(InputError::new(
                    "--plot",
                    "draws the plain theory: leave out --plot or --cooling-rate",
                ));
            }
            Some((
                rates,
                scope.map_or(ZetaScope::default(), ZetaScopeChoice::scope),
            ))
        }
        (None, Some(_)) => {
            return Err(InputError::new(
                "--zeta-scope",
                "is only used with --cooling-rate (where the measured ζ₀* enters)",
            ))
        }
        (None, None) => None,
    };
    if let Some(path) = &args.plot {
        plot::check_extension("--plot", path)?;
        check_output_file("--plot", path)?;
    }
    Ok((
        Inputs {
            es,
            phis,
            variants: args.sonine.variants(),
            growth,
            cooling,
        },
        warnings,
    ))
}

/// Run `theory`.
pub fn run(args: TheoryArgs) -> anyhow::Result<()> {
    let (inputs, warnings) = validate(&args)?;
    for w in warnings {
        eprintln!("{w}");
    }
    let points = evaluate_all(&inputs);
    let growth = inputs.growth.as_ref().map(|(l, ks)| (*l, ks.as_slice()));
    let scope = inputs.cooling.as_ref().map(|c| c.1);
    let rows: Vec<Row> = points.iter().map(|c| Row::new(c, growth, scope)).collect();
    let text = match args.format {
        Format::Json => serde_json::to_string_pretty(&rows)? + "\n",
        Format::Csv => csv(&rows)?,
        Format::Table => table(&points, &rows, &inputs),
    };
    super::write_stdout(&text)?;
    if let Some(path) = &args.plot {
        plot::plot_critical_lengths(path, &inputs.es, &inputs.phis, &inputs.variants)?;
        super::wrote::say_wrote(std::slice::from_ref(path));
    }
    Ok(())
}

/// The rows `theory --format json` prints, as JSON values, and the warnings it prints on stderr
/// (φ above 0.3): the same checks and rows, for a binding (the Python package). `--format` and
/// `--plot` are not looked at beyond their checks.
pub fn json_rows(args: &TheoryArgs) -> anyhow::Result<(Vec<serde_json::Value>, Vec<String>)> {
    let (inputs, warnings) = validate(args)?;
    let points = evaluate_all(&inputs);
    let growth = inputs.growth.as_ref().map(|(l, ks)| (*l, ks.as_slice()));
    let scope = inputs.cooling.as_ref().map(|c| c.1);
    let rows = points
        .iter()
        .map(|c| serde_json::to_value(Row::new(c, growth, scope)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((rows, warnings))
}

/// Every (e, φ, variant) point, once per measured cooling rate when there are any.
fn evaluate_all(inputs: &Inputs) -> Vec<Coefficients> {
    let mut points = Vec::new();
    for &e in &inputs.es {
        for &phi in &inputs.phis {
            for &s in &inputs.variants {
                match &inputs.cooling {
                    None => points.push(evaluate(e, phi, s)),
                    Some((rates, scope)) => points.extend(
                        rates
                            .iter()
                            .map(|&r| evaluate_measured(e, phi, s, r, *scope)),
                    ),
                }
            }
        }
    }
    points
}

/// CSV: the JSON keys as header (null as an empty field); with growth rates, one line per k.
fn csv(rows: &[Row]) -> anyhow::Result<String> {
    let mut out = String::new();
    let cell = |v: &serde_json::Value| match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    for (i, row) in rows.iter().enumerate() {
        let value = serde_json::to_value(row)?;
        let serde_json::Value::Object(map) = value else {
            anyhow::bail!("internal: a theory row is not a JSON object");
        };
        let base: Vec<(String, String)> = map
            .iter()
            .filter(|(k, _)| k.as_str() != "growth_rates")
            .map(|(k, v)| (k.clone(), cell(v)))
            .collect();
        let growth_cols = [
            "kl_over_2pi",
            "k",
            "s_transverse",
            "s_long1_re",
            "s_long1_im",
            "s_long2_re",
            "s_long2_im",
            "s_long3_re",
            "s_long3_im",
        ];
        if i == 0 {
            let mut header: Vec<&str> = base.iter().map(|(k, _)| k.as_str()).collect();
            if row.growth_rates.is_some() {
                header.extend(growth_cols);
            }
            writeln!(out, "{}", header.join(","))?;
        }
        let base_line: Vec<&str> = base.iter().map(|(_, v)| v.as_str()).collect();
        let base_line = base_line.join(",");
        match &row.growth_rates {
            None => writeln!(out, "{base_line}")?,
            Some(gs) => {
                for g in gs {
                    let num = |x: f64| cell(&serde_json::json!(x));
                    let mut cells = vec![num(g.kl_over_2pi), num(g.k), num(g.s_transverse)];
                    for z in &g.s_longitudinal {
                        cells.push(num(z.re));
                        cells.push(num(z.im));
                    }
                    writeln!(out, "{base_line},{}", cells.join(","))?;
                }
            }
        }
    }
    Ok(out)
}

fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "stable".to_string(), |v| format!("{v:.3}"))
}

/// The human-readable table, the statements the paper makes, and growth rates when asked.
fn table(points: &[Coefficients], rows: &[Row], inputs: &Inputs) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Enskog Navier–Stokes theory (docs/theory.md); lengths in units of d, reduced coefficients as in GD99"
    );
    let _ = writeln!(
        out,
        "{:>6} {:>6} {:>9} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7} {:>11} {:>11} {:>8}",
        "e",
        "phi",
        "sonine",
        "chi",
        "a2",
        "zeta0*",
        "eta*",
        "kappa*",
        "mu*",
        "Cp",
        "g",
        "L_vortex/d",
        "L_cluster/d",
        "first"
    );
    let measured = inputs.cooling.is_some();
    if measured {
        let _ = writeln!(
            out,
            "(each row with ζ0* scaled by R/haff_rate: R = the cooling_rate column, ζ0* and L as evaluated)"
        );
    }
    for c in points {
        let _ = writeln!(
            out,
            "{:>6.3} {:>6.3} {:>9} {:>8} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7} {:>11} {:>11} {:>8}",
            c.e,
            c.phi,
            c.sonine.name(),
            fixed(c.chi, 5),
            fixed(c.a2, 5),
            fixed(c.zeta0, 5),
            fixed(c.transport.eta, 5),
            fixed(c.transport.kappa, 5),
            fixed(c.transport.mu, 5),
            fixed(c.cp, 4),
            fixed(c.g, 4),
            opt(c.l_vortex),
            if c.heat_mode_ill_posed() {
                "ill-posed".to_string()
            } else {
                opt(c.l_cluster)
            },
            c.first_instability().unwrap_or("none"),
        );
        if measured {
            // The cooling rate on the row's own line, so the columns above stay as they were.
            out.pop();
            let _ = writeln!(out, "  cooling_rate {}", fixed(c.haff_rate(), 5));
        }
    }
    let _ = writeln!(out);
    for &e in &inputs.es {
        let _ = writeln!(
            out,
            "e = {e}: Haff cooling d ln T/d(cpp) = {} (haff_rate {}, independent of phi)",
            fixed(crate::theory::haff::dlnt_dcpp(e), 5),
            fixed(crate::theory::haff::haff_rate(e), 5)
        );
    }
    // The paper's statements: which instability comes first per variant, and how far apart the
    // two variants' L_cluster are (of the plain theory: with several cooling rates per point the
    // statements would mix them).
    for &e in inputs.es.iter().filter(|_| !measured) {
        for &phi in &inputs.phis {
            let at = |s: Sonine| {
                points
                    .iter()
                    .find(|c| c.e == e && c.phi == phi && c.sonine == s)
            };
            let mut parts = Vec::new();
            for &s in &inputs.variants {
                if let Some(c) = at(s) {
                    let order = match (c.l_vortex, c.l_cluster) {
                        _ if c.heat_mode_ill_posed() => {
                            "kappa*·Cp < mu*: heat mode ill-posed, no L_cluster".to_string()
                        }
                        (Some(v), Some(l)) if v < l => "L_vortex < L_cluster".to_string(),
                        (Some(v), Some(l)) if l < v => "L_cluster < L_vortex".to_string(),
                        (Some(_), Some(_)) => "L_vortex = L_cluster".to_string(),
                        (Some(_), None) => "clusters stable at every L".to_string(),
                        (None, Some(_)) => "vortices stable at every L".to_string(),
                        (None, None) => "stable at every L".to_string(),
                    };
                    parts.push(format!("{}: {order}", s.name()));
                }
            }
            if let (Some(st), Some(md)) = (at(Sonine::Standard), at(Sonine::Modified)) {
                if let (Some(a), Some(b)) = (st.l_cluster, md.l_cluster) {
                    parts.push(format!(
                        "L_cluster modified/standard − 1 = {:+.1} %",
                        100.0 * (b / a - 1.0)
                    ));
                }
            }
            let _ = writeln!(out, "e = {e}, phi = {phi}: {}", parts.join("; "));
        }
    }
    let _ = writeln!(
        out,
        "zeta_U = {ZETA_U} in the growth rates (GD99's first-order cooling-rate coefficient is not implemented; it does not move the zero crossings)"
    );
    if let Some((l, _)) = &inputs.growth {
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "Growth rates per collision per particle at L/d = {l} (k in 1/d; s_long sorted by real part)"
        );
        for row in rows {
            let _ = writeln!(out, "e = {}, phi = {}, {}:", row.e, row.phi, row.sonine);
            let _ = writeln!(
                out,
                "  {:>8} {:>9} {:>12} {:>24} {:>24} {:>24}",
                "kL/2pi",
                "k",
                "s_transverse",
                "s_long1 (re, im)",
                "s_long2 (re, im)",
                "s_long3 (re, im)"
            );
            for g in row.growth_rates.iter().flatten() {
                let z = |i: usize| {
                    format!(
                        "({:+.5}, {:+.5})",
                        g.s_longitudinal[i].re, g.s_longitudinal[i].im
                    )
                };
                let _ = writeln!(
                    out,
                    "  {:>8} {:>9.5} {:>+12.5} {:>24} {:>24} {:>24}",
                    g.kl_over_2pi,
                    g.k,
                    g.s_transverse,
                    z(0),
                    z(1),
                    z(2)
                );
            }
        }
    }
    out
}
