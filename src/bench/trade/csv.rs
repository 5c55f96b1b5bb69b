//! `trade.csv`: the trade's numbers written, and read back for `bench --trade --replot`.

use super::{Estimate, Observables, Trade, TradePlan, TradePoint};
use crate::bench::plan::System;
use crate::precision::Precision;
use crate::protocol::engine::EngineKind;

/// The CSV columns of `trade.csv`.
pub const CSV_HEADER: &str = "engine,softness,steps_per_contact,precision,haff_rate,haff_rate_se,haff_error,haff_error_se,a2,a2_se,a2_error,a2_error_se,frequency,frequency_se,frequency_error,frequency_error_se,error,cpu_s_per_100cpp,particle_steps_per_cpu_s,pareto";

/// `trade.csv`: edmd's row first (errors 0 by definition), then one row per point.
pub fn csv(trade: &Trade) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    // Each observable's four columns: its mean and standard error, then those of its error
    // (edmd's are 0 by definition).
    let observables = |values: [Estimate; 3], errors: [Estimate; 3]| -> String {
        values
            .iter()
            .zip(errors)
            .map(|(v, e)| format!("{},{},{},{},", v.mean, v.se, e.mean, e.se))
            .collect()
    };
    let exact = [Estimate::default(); 3];
    out.push_str(&format!(
        "edmd,,,f64,{}0,{},,true\n",
        observables(trade.edmd.each(), exact),
        trade.edmd_cpu_s_per_100cpp
    ));
    for p in &trade.points {
        out.push_str(&format!(
            "{},{}{},{},{},{}\n",
            p.setting_cells(","),
            observables(p.dem.each(), p.errors()),
            p.error(),
            p.cpu_s_per_100cpp,
            p.particle_steps_per_cpu_s,
            p.pareto
        ));
    }
    out
}

/// Read back a `trade.csv` written by [`csv`] (to redraw the plot without measuring again,
/// `bench --trade --replot`): the edmd row and the points. The plan's engines, grids and
/// precisions are those of the rows, in order; `system` is the one measured (the CSV does not
/// hold it); what the CSV does not hold either (cpp, seeds, threads, adapter, load) is 0 or
/// `None`, so the result is for [`csv`] and [`super::report::plot`], not for
/// [`super::report::markdown`].
pub fn read_csv(text: &str, system: System) -> Result<Trade, String> {
    let mut lines = text.lines();
    if lines.next() != Some(CSV_HEADER) {
        return Err("the first line is not trade.csv's header".into());
    }
    let mut edmd = None;
    let mut points = Vec::new();
    for (k, line) in lines.enumerate() {
        let bad = |what: &str| format!("line {}: {what}", k + 2);
        let v: Vec<&str> = line.split(',').collect();
        if v.len() != CSV_HEADER.split(',').count() {
            return Err(bad("wrong number of columns"));
        }
        let num = |i: usize| -> Result<f64, String> {
            v[i].parse::<f64>()
                .map_err(|_| bad(&format!("'{}' is not a number", v[i])))
        };
        let est = |i: usize| -> Result<Estimate, String> {
            Ok(Estimate {
                mean: num(i)?,
                se: num(i + 1)?,
            })
        };
        let obs = Observables {
            haff_rate: est(4)?,
            a2: est(8)?,
            frequency: est(12)?,
        };
        if v[0] == "edmd" {
            edmd = Some((obs, num(17)?));
            continue;
        }
        let engine = match EngineKind::parse(v[0]) {
            Some(e @ (EngineKind::DemCpu | EngineKind::DemGpu)) => e,
            _ => return Err(bad(&format!("'{}' is not a dem engine", v[0]))),
        };
        let precision = match v[3] {
            "f32" => Precision::F32,
            "f64" => Precision::F64,
            other => return Err(bad(&format!("'{other}' is not a precision"))),
        };
        points.push(TradePoint {
            engine,
            softness: num(1)?,
            steps_per_contact: num(2)?,
            precision,
            dem: obs,
            haff_error: est(6)?,
            a2_error: est(10)?,
            frequency_error: est(14)?,
            cpu_s_per_100cpp: num(17)?,
            particle_steps_per_cpu_s: num(18)?,
            pareto: v[19] == "true",
        });
    }
    let (edmd, edmd_cost) = edmd.ok_or("no edmd row")?;
    let mut engines: Vec<EngineKind> = Vec::new();
    let mut precisions: Vec<Precision> = Vec::new();
    let (mut cpu_grid, mut gpu_grid) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    for q in &points {
        if !engines.contains(&q.engine) {
            engines.push(q.engine);
        }
        if !precisions.contains(&q.precision) {
            precisions.push(q.precision);
        }
        let (eps, spc): &mut (Vec<f64>, Vec<f64>) = match q.engine {
            EngineKind::DemGpu => &mut gpu_grid,
            _ => &mut cpu_grid,
        };
        if !eps.contains(&q.softness) {
            eps.push(q.softness);
        }
        if !spc.contains(&q.steps_per_contact) {
            spc.push(q.steps_per_contact);
        }
    }
    Ok(Trade {
        plan: TradePlan {
            system,
            softness: cpu_grid.0,
            steps_per_contact: cpu_grid.1,
            precisions,
            cpp: 0.0,
            seeds: 0,
            edmd_seeds: 0,
            threads: 0,
            max_steps_per_cpp: f64::INFINITY,
            max_neighbours: None,
            engines,
            gpu_softness: gpu_grid.0,
            gpu_steps_per_contact: gpu_grid.1,
        },
        edmd,
        edmd_cpu_s_per_100cpp: edmd_cost,
        points,
        gpu_adapter: None,
        gpu_software: false,
        load_start: None,
    })
}
